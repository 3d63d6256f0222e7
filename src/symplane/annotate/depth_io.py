"""Depth maps made elsewhere, and the maps of a run written next to its ``planes.json``.

:func:`dense_depth` resolves the ``depth`` option of :func:`~symplane.annotate.annotate_scene`
and ``symplane annotate --depth``: ``"stereo"`` (:func:`~symplane.annotate.stereo_depth`),
``"sparse"`` (no dense depth: the SfM points lift the matches) or a folder of maps.

A folder holds one file per image, found by the image's name (``01.jpg``, or ``sub/01.jpg``
for a name with folders), in the first of these forms that exists:

``NAME.geometric.bin``, ``NAME.photometric.bin``, ``NAME.bin``
    COLMAP's dense depth maps (``dense/stereo/depth_maps``): the text header
    ``width&height&channels&`` and then ``width * height`` little-endian float32 values, the
    first row first (COLMAP writes the ``(width, height, channels)`` array in column-major
    order, i.e. ``u`` varies fastest; ``scripts/python/read_write_dense.py`` of COLMAP reads it
    so). One channel.
``NAME.npy``, ``STEM.npy``
    A 2D float array (float16/32/64 or integers), no pickles. ``depth/NAME.npy`` written by
    :func:`write_depth_maps` is of this form, so a run's maps can be read back.
``NAME.png``, ``STEM.png``
    A 16-bit grayscale PNG in millimetres (the convention of Kinect-style sensors and many
    datasets).

In every form 0 means no depth. A file must cover its image: the image's size or a uniform
downscale of it (:func:`~symplane.annotate.scene.is_resized_size`); its depths must be finite
and non-negative. Anything else is an error naming the file.

**Hostile files** (the promises of the Guarantees page): the size a file declares (the COLMAP
header, the ``.npy`` header, the PNG's ``IHDR`` with every chunk's CRC checked) is checked
against :data:`symplane.errors.MAX_IMAGE_PIXELS`, and in a folder against its image, before
any data is read or decoded; a file over :data:`symplane.errors.MAX_FILE_BYTES` is refused
unread; ``.npy`` pickles are never loaded; only regular files are opened, and nothing outside
the folder is read, whether an image name leads there or a symbolic link does (a standalone
file: nothing outside its own folder).

**Scale alignment.** Depth made elsewhere is in its own units (metres, millimetres, an
arbitrary scale); the SfM frame has its own arbitrary scale. Each map is multiplied by the
factor ``s = median(z_sfm / z_map)`` over the SfM points the image observes, where ``z_sfm`` is
the point's depth in the camera and ``z_map`` the map's depth at its keypoint (nearest map
pixel, which must hold a depth). The record of each map reports ``s``, the number of points and
the median relative residual ``|s z_map - z_sfm| / z_sfm`` (``align_error``). An image with
fewer than :data:`MIN_ALIGN_POINTS` usable points takes the median factor of the others; a
scene without SfM points is aligned on its frames' own depth maps (a synthetic scene), and a
scene with neither cannot be aligned (an error).
"""

from __future__ import annotations

import io
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from .. import errors
from .._internal.checks import check_bool, check_instance
from .._internal.io import (
    check_image_size,
    check_path,
    inside,
    load_npy,
    npy_header,
    png_header,
    require_file,
    within,
    write_bytes_atomic,
)
from .._internal.optional import require
from .._internal.types import FloatArray
from ..errors import AnnotationInputError, FileFormatError, InvalidArgumentError
from ._settings import ExecutorLike, check_executor, check_workers
from .candidates import ProgressFn
from .depth import DepthMaps, DepthRecord, DepthSettings, stereo_depth
from .scene import Frame, SceneImages, is_resized_size

__all__ = [
    "DEPTH_CHOICES",
    "MIN_ALIGN_POINTS",
    "check_depth_option",
    "dense_depth",
    "find_depth_file",
    "read_depth_folder",
    "read_depth_map",
    "write_depth_maps",
]

#: Fewest SfM points an image's own scale factor is computed from.
MIN_ALIGN_POINTS = 10
# The COLMAP header: three integers and three '&', well under this many bytes.
_HEADER_MAX = 64
# Pixels of a frame's own depth map sampled as alignment points when it has no SfM points.
_DEPTH_SAMPLES = 4000
_MM = 1000.0
# Digits in one number of the COLMAP header: far more than any allowed size.
_HEADER_DIGITS = 12
_FLOAT32_MAX = float(np.finfo(np.float32).max)


def _candidates(folder: Path, name: str) -> list[Path]:
    stem = Path(name).with_suffix("").as_posix()
    forms = [
        f"{name}.geometric.bin",
        f"{name}.photometric.bin",
        f"{name}.bin",
        f"{name}.npy",
        f"{stem}.npy",
        f"{name}.png",
        f"{stem}.png",
    ]
    out: list[Path] = []
    for form in forms:
        p = folder / form
        if p not in out:
            out.append(p)
    return out


def find_depth_file(folder: str | Path, name: str) -> Path:
    """The depth file of image ``name`` in ``folder`` (the first form of the module docstring).

    Parameters
    ----------
    folder : str or Path
        The depth folder.
    name : str
        The image's name (a frame name, e.g. ``"01.jpg"``).

    Returns
    -------
    Path
        The file.

    Raises
    ------
    AnnotationInputError
        If the folder holds none of the forms, naming the image and the files looked for.
    FileFormatError
        If the image name leads outside ``folder`` (absolute, ``..``), or a file looked for is
        a symbolic link that does.
    InvalidArgumentError
        If ``folder`` is not a path (:class:`ArgumentTypeError`).

    Shapes
    ------
    - not applicable (a path)

    Examples
    --------
    >>> import tempfile
    >>> root = Path(tempfile.mkdtemp())
    >>> _ = np.save(root / "a.npy", np.ones((2, 2)))
    >>> find_depth_file(root, "a.jpg").name
    'a.npy'
    """
    func = "find_depth_file"
    root = check_path(folder, func, "folder", file=False)
    inside(root, str(name), func, source="the image name")
    tried = _candidates(root, str(name))
    for p in tried:
        if p.is_symlink():
            within(root, p, func)  # a link out of the folder is not followed
        if p.is_file():
            return p
    raise AnnotationInputError(
        f"{func}: the depth folder {str(root)!r} has no depth map of image {name!r} (looked for "
        f"{', '.join(p.name for p in tried[:1] + tried[3:4] + tried[5:6])} and the other forms)"
    )


# --------------------------------------------------------------------------- one file
def _bad(path: Path, func: str, why: str) -> FileFormatError:
    return FileFormatError(f"{func}: {str(path)!r} {why}")


_SizeCheck = Callable[[int, int], None]


def _read_bytes(path: Path, func: str) -> bytes:
    """The bytes of a regular file of at most ``MAX_FILE_BYTES`` (checked before reading)."""
    size = path.stat().st_size
    if size > errors.MAX_FILE_BYTES:
        raise _bad(
            path,
            func,
            f"is {size} bytes, more than symplane.errors.MAX_FILE_BYTES = {errors.MAX_FILE_BYTES}",
        )
    with open(path, "rb") as fh:
        raw = fh.read(errors.MAX_FILE_BYTES + 1)
    if len(raw) > errors.MAX_FILE_BYTES:  # it grew since stat()
        raise _bad(path, func, "is larger than symplane.errors.MAX_FILE_BYTES")
    return raw


def _declared(path: Path, func: str, size: tuple[int, int], *, fits: _SizeCheck | None) -> None:
    """The size a header declares: within the pixel limit, and what the caller expects."""
    check_image_size(*size, f"{func}: {str(path)!r}")
    if fits is not None:
        fits(*size)


def _colmap_header(raw: bytes, path: Path, func: str) -> tuple[int, int, int, int]:
    """``(width, height, channels, data offset)`` of a COLMAP dense map's text header."""
    head = raw[:_HEADER_MAX]
    ends = [i for i, b in enumerate(head) if b == ord("&")][:3]
    if len(ends) < 3:
        raise _bad(path, func, "is not a COLMAP depth map (no 'width&height&channels&' header)")
    parts = head[: ends[2]].split(b"&")
    # ASCII digits only: int() would also take signs, spaces and underscores
    if not all(p.isdigit() and len(p) <= _HEADER_DIGITS for p in parts):
        raise _bad(path, func, f"has a malformed COLMAP header {head[: ends[2] + 1]!r}")
    width, height, channels = (int(p) for p in parts)
    return width, height, channels, ends[2] + 1


def _read_colmap_bin(path: Path, func: str, fits: _SizeCheck | None) -> FloatArray:
    raw = _read_bytes(path, func)
    width, height, channels, start = _colmap_header(raw, path, func)
    if channels != 1:
        raise _bad(path, func, f"has {channels} channels; a depth map has 1 (a normal map?)")
    _declared(path, func, (height, width), fits=fits)
    data = raw[start:]
    if len(data) != 4 * width * height:
        raise _bad(
            path,
            func,
            f"holds {len(data)} bytes of data; its header declares {width}x{height} float32 "
            f"values, {4 * width * height} bytes",
        )
    # u varies fastest, then v: row-major (H, W) (module docstring).
    out: FloatArray = np.frombuffer(data, dtype="<f4").reshape(height, width).astype(np.float64)
    return out


def _read_npy(path: Path, func: str, fits: _SizeCheck | None) -> FloatArray:
    shape = npy_header(path, func, kinds="fiu")  # no pickles, nothing but the header read
    if not (len(shape) == 2 or (len(shape) == 3 and shape[2] == 1)):
        raise _bad(path, func, f"holds an array of shape {shape}; a depth map is (H, W)")
    _declared(path, func, (shape[0], shape[1]), fits=fits)
    arr = load_npy(path, func, shape=shape, kinds="fiu")
    return np.asarray(arr, dtype=np.float64).reshape(shape[0], shape[1])


def _read_png16(path: Path, func: str, fits: _SizeCheck | None) -> FloatArray:
    raw = _read_bytes(path, func)
    where = f"{func}: {str(path)!r}"
    _, (width, height, depth, colour, _) = png_header(raw, where)  # every chunk's CRC checked
    if depth != 16 or colour != 0:
        raise _bad(
            path,
            func,
            f"must be a 16-bit grayscale PNG of millimetres; got bit depth {depth}, colour "
            f"type {colour}",
        )
    _declared(path, func, (height, width), fits=fits)
    cv2 = require("cv2", func)
    try:
        img = cv2.imdecode(np.frombuffer(raw, np.uint8), cv2.IMREAD_UNCHANGED)
    except cv2.error as err:  # a header that passed, and a body OpenCV refuses
        raise _bad(path, func, f"cannot be decoded as a 16-bit PNG ({err})") from None
    if img is None or img.dtype != np.uint16 or img.shape != (height, width):
        raise _bad(path, func, "cannot be decoded as a 16-bit PNG (truncated or corrupt?)")
    out: FloatArray = img.astype(np.float64) / _MM
    return out


_READERS = {".bin": _read_colmap_bin, ".npy": _read_npy, ".png": _read_png16}


def _read_map(p: Path, func: str, fits: _SizeCheck | None = None) -> FloatArray:
    """One checked map (``read_depth_map``); ``fits`` checks the declared size before reading."""
    reader = _READERS.get(p.suffix.lower())
    if reader is None:
        raise InvalidArgumentError(
            f"{func}: {str(p)!r} is not a depth map file (.bin COLMAP, .npy, .png 16-bit mm)"
        )
    if p.exists() and not p.is_file():  # a FIFO, a socket or a folder is never opened
        raise _bad(p, func, "is not a regular file")
    require_file(p, func)
    z = reader(p, func, fits)
    finite = np.isfinite(z)
    if not finite.all():
        bad = int((~finite).sum())
        raise _bad(p, func, f"holds {bad} non-finite depth(s) (NaN or inf); use 0 for no depth")
    neg = z < 0
    if neg.any():
        raise _bad(
            p,
            func,
            f"holds {int(neg.sum())} negative depth(s) (the least {float(z.min()):g}); use 0 "
            "for no depth",
        )
    return z


def read_depth_map(path: str | Path) -> FloatArray:
    """One depth map file: COLMAP ``.bin``, ``.npy`` or 16-bit PNG in millimetres.

    Parameters
    ----------
    path : str or Path
        The file (format by its suffix, see the module docstring).

    Returns
    -------
    ndarray
        The depths as float64 (PNG: converted to metres), 0 = no depth. Not aligned.

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    FileFormatError
        If the file is not a regular file (a FIFO is never opened), is not a depth map of its
        format (a malformed header, a wrong channel or bit depth, a PNG chunk failing its CRC,
        truncated data, a COLMAP map with bytes after its data, a header declaring more than
        :data:`symplane.errors.MAX_IMAGE_PIXELS` pixels, a pickled or non-numeric ``.npy``,
        more than :data:`symplane.errors.MAX_FILE_BYTES` bytes), holds non-finite or negative
        depths, or is a symbolic link that leads out of its folder; the message names the file.
    InvalidArgumentError
        If the suffix is none of ``.bin``, ``.npy``, ``.png`` (or ``path`` is not a path).

    Shapes
    ------
    - return: ``(H, W)``

    Examples
    --------
    >>> import tempfile
    >>> p = Path(tempfile.mkdtemp()) / "a.jpg.bin"
    >>> _ = p.write_bytes(b"3&2&1&" + np.arange(6, dtype="<f4").tobytes())
    >>> read_depth_map(p)
    array([[0., 1., 2.],
           [3., 4., 5.]])
    >>> _ = p.write_bytes(b"3&2&1&" + np.float32([1, 2, 3, 4, 5, -6]).tobytes())
    >>> read_depth_map(p)
    Traceback (most recent call last):
    ...
    symplane.errors.FileFormatError: read_depth_map: '...a.jpg.bin' holds 1 negative depth(s) ...
    """
    func = "read_depth_map"
    p = check_path(path, func, "path")
    within(p.parent, p, func)  # a link that leads out of the file's folder is not followed
    return _read_map(p, func)


# --------------------------------------------------------------------------- a folder
def _alignment_samples(frame: Frame, z: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``(z_map, z_ref)`` at the frame's SfM keypoints, or at its own depth map's pixels."""
    h, w = z.shape
    sx, sy = w / frame.width, h / frame.height
    if frame.sparse is not None and len(frame.sparse):
        uv = np.asarray(frame.sparse.uv, dtype=np.float64)
        pose = np.asarray(frame.cam_from_world, dtype=np.float64)
        ref = np.asarray(frame.sparse.xyz, dtype=np.float64) @ pose[2, :3] + pose[2, 3]
        r = np.rint((uv + 0.5) * np.array([sx, sy]) - 0.5).astype(np.int64)
        ok = (r[:, 0] >= 0) & (r[:, 0] < w) & (r[:, 1] >= 0) & (r[:, 1] < h) & (ref > 0)
        zm = np.where(ok, z[np.clip(r[:, 1], 0, h - 1), np.clip(r[:, 0], 0, w - 1)], 0.0)
        ok &= zm > 0
        return zm[ok], ref[ok]
    if frame.depth is not None:
        own = np.asarray(frame.depth, dtype=np.float64)
        oh, ow = own.shape
        step = max(1, int(np.sqrt(h * w / _DEPTH_SAMPLES)))
        v, u = np.mgrid[step // 2 : h : step, step // 2 : w : step]
        # the same image pixel in the frame's own map
        ou = np.clip(np.rint((u + 0.5) * ow / w - 0.5).astype(np.int64), 0, ow - 1)
        ov = np.clip(np.rint((v + 0.5) * oh / h - 0.5).astype(np.int64), 0, oh - 1)
        zm, ref = z[v, u].ravel(), own[ov, ou].ravel()
        ok = (zm > 0) & np.isfinite(ref) & (ref > 0)
        if frame.valid is not None:
            ok &= np.asarray(frame.valid)[ov, ou].ravel()
        return zm[ok], ref[ok]
    return np.zeros(0), np.zeros(0)


def _covers(path: Path, frame: Frame, func: str) -> _SizeCheck:
    """The check that a declared map size is its image's or a uniform downscale of it."""

    def fits(height: int, width: int) -> None:
        larger = height > frame.height or width > frame.width  # a downscale, never more
        if larger or not is_resized_size(height, width, frame.height, width=frame.width):
            raise FileFormatError(
                f"{func}: {str(path)!r} is {width}x{height} pixels, but image {frame.name!r} "
                f"is {frame.width}x{frame.height}; a depth map must be the image's size or a "
                "uniform downscale of it"
            )

    return fits


def read_depth_folder(folder: str | Path, scene: SceneImages, *, align: bool = True) -> DepthMaps:
    """The depth maps of a scene's frames from a folder, scale-aligned to its SfM points.

    Parameters
    ----------
    folder : str or Path
        The folder (file names and formats in the module docstring).
    scene : SceneImages
        The frames to find maps for.
    align : bool
        Scale each map to the SfM frame (module docstring); False keeps the depths as they are
        (maps already in the SfM frame's units, such as a run's own ``depth/``).

    Returns
    -------
    DepthMaps
        ``source = "folder"``; each record has the file, the factor ``scale``, ``n_aligned``
        and ``align_error``.

    Raises
    ------
    AnnotationInputError
        If ``folder`` is not a directory, misses an image's map (the message names the image
        and the files looked for), or no frame can be aligned (no SfM points, no depth).
    FileFormatError
        If a map is not the size of its image nor a uniform downscale of it (checked from its
        header, before its data is read), is not a valid depth map (:func:`read_depth_map`),
        lies outside ``folder`` (:func:`find_depth_file`), or its depths exceed float32 once
        aligned; the message names the file.
    InvalidArgumentError
        If ``folder`` is not a path or ``align`` not a bool (:class:`ArgumentTypeError`).

    Shapes
    ------
    - ``result.maps[k]``: the file's ``(h, w)``

    Examples
    --------
    >>> import tempfile
    >>> from symplane.annotate import Frame
    >>> root = Path(tempfile.mkdtemp())
    >>> f = Frame("a.jpg", np.eye(3), np.eye(4), 40, 20, depth=np.full((20, 40), 2.0))
    >>> _ = np.save(root / "a.jpg.npy", np.full((10, 20), 4.0))   # half size, other units
    >>> d = read_depth_folder(root, SceneImages([f], np.zeros((0, 3))))
    >>> d.maps[0].shape, float(d.maps[0].max()), d.records[0].scale
    ((10, 20), 2.0, 0.5)
    """
    func = "read_depth_folder"
    root = check_path(folder, func, "folder", file=False)
    check_instance(scene, SceneImages, func, name="scene")
    check_bool(align, func, "align")
    if not root.is_dir():
        raise AnnotationInputError(f"{func}: {str(root)!r} is not a directory (`folder`)")
    raw: list[FloatArray] = []
    files: list[Path] = []
    seconds: list[float] = []
    for f in scene.frames:
        t0 = time.perf_counter()
        p = find_depth_file(root, f.name)
        raw.append(_read_map(p, func, _covers(p, f, func)))
        files.append(p)
        seconds.append(time.perf_counter() - t0)
    scales, counts, errors = _align(scene, raw, align=align, where=(root, func))
    maps = [_scaled(s * z, p, func) for s, z, p in zip(scales, raw, files, strict=True)]
    records = []
    for k, f in enumerate(scene.frames):
        own = counts[k] >= MIN_ALIGN_POINTS
        note = None
        if align and not own:
            note = f"{counts[k]} SfM points on the map (< {MIN_ALIGN_POINTS}): the median scale"
        records.append(
            DepthRecord(
                f.name,
                "file",
                (int(raw[k].shape[0]), int(raw[k].shape[1])),
                float((maps[k] > 0).mean()),
                seconds=seconds[k],
                file=str(files[k]),
                scale=float(scales[k]),
                n_aligned=int(counts[k]) if align else 0,
                align_error=errors[k],
                note=note,
            )
        )
    return DepthMaps("folder", maps, records, {"folder": str(root), "aligned": align})


def _scaled(z: FloatArray, path: Path, func: str) -> npt.NDArray[np.float32]:
    """An aligned map as float32; a depth that the scale factor took past float32 is an error."""
    if z.size and float(z.max()) > _FLOAT32_MAX:
        raise _bad(
            path,
            func,
            f"holds depths that, scaled to the SfM frame, reach {float(z.max()):g} and exceed "
            "float32 (a map of mixed or wrong units?)",
        )
    return z.astype(np.float32)


def _align(
    scene: SceneImages, raw: list[FloatArray], *, align: bool, where: tuple[Path, str]
) -> tuple[list[float], list[int], list[float | None]]:
    """Per-frame scale factors, the points behind them and the residual after scaling."""
    root, func = where
    m = len(raw)
    if not align:
        return [1.0] * m, [0] * m, [None] * m
    samples = [_alignment_samples(f, z) for f, z in zip(scene.frames, raw, strict=True)]
    counts = [len(zm) for zm, _ in samples]
    own = [
        float(np.median(ref / zm)) if n >= MIN_ALIGN_POINTS else None
        for (zm, ref), n in zip(samples, counts, strict=True)
    ]
    known = [s for s in own if s is not None]
    if not known:
        raise AnnotationInputError(
            f"{func}: cannot align the depth maps of {str(root)!r} to the scene: no image has "
            f"{MIN_ALIGN_POINTS} SfM points (or depth pixels) on its map"
        )
    fallback = float(np.median(known))
    scales = [s if s is not None else fallback for s in own]
    errors: list[float | None] = []
    for (zm, ref), s in zip(samples, scales, strict=True):
        errors.append(float(np.median(np.abs(s * zm - ref) / ref)) if len(zm) else None)
    return scales, counts, errors


def write_depth_maps(folder: str | Path, depth: DepthMaps) -> list[Path]:
    """Write each map as ``folder/<frame name>.npy`` (float32, 0 = no depth), atomically.

    Parameters
    ----------
    folder : str or Path
        The folder (created, as are the sub-folders of names with folders).
    depth : DepthMaps
        The maps.

    Returns
    -------
    list of Path
        The files, in frame order; :func:`read_depth_folder` with ``align=False`` reads them
        back exactly.

    Raises
    ------
    FileFormatError
        If a frame name leads outside ``folder`` (absolute, or with ``..``).
    OSError
        If the folder is not writable.

    Shapes
    ------
    - one file per map, of the map's ``(h, w)``

    Examples
    --------
    >>> import tempfile
    >>> d = DepthMaps("given", [np.ones((2, 3), np.float32)],
    ...               [DepthRecord("a.jpg", "given", (2, 3), 1.0)])
    >>> [p.name for p in write_depth_maps(tempfile.mkdtemp(), d)]
    ['a.jpg.npy']
    """
    func = "write_depth_maps"
    root = check_path(folder, func, "folder", file=False)
    check_instance(depth, DepthMaps, func, name="depth")
    out = []
    for rec, m in zip(depth.records, depth.maps, strict=True):
        dest = inside(root, f"{rec.name}.npy", func, source=f"frame {rec.name!r}")
        dest.parent.mkdir(parents=True, exist_ok=True)
        write_bytes_atomic(dest, _npy_bytes(np.ascontiguousarray(m, dtype=np.float32)))
        out.append(dest)
    return out


def _npy_bytes(array: npt.NDArray[np.float32]) -> bytes:
    buf = io.BytesIO()
    np.save(buf, array, allow_pickle=False)
    return buf.getvalue()


# --------------------------------------------------------------------------- the option
#: The named values of the ``depth`` option (anything else is a folder).
DEPTH_CHOICES = ("stereo", "sparse")


def check_depth_option(value: Any, func: str, name: str = "depth") -> str | Path:
    """``"stereo"``, ``"sparse"``, or the folder ``value`` names (which must be a directory).

    The check of the ``depth`` option of :func:`~symplane.annotate.annotate_scene` and of
    ``symplane annotate --depth``, done before any slow step.

    Shapes
    ------
    - not applicable

    Examples
    --------
    >>> import tempfile
    >>> check_depth_option("stereo", "annotate_scene")
    'stereo'
    >>> folder = tempfile.mkdtemp()
    >>> check_depth_option(folder, "annotate_scene") == Path(folder)
    True
    >>> check_depth_option("dense", "annotate_scene")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    symplane.errors.AnnotationInputError: annotate_scene: `depth` must be 'stereo', 'sparse' or ...
    """
    if isinstance(value, str) and value in DEPTH_CHOICES:
        return value
    if isinstance(value, (str, os.PathLike)):
        folder = check_path(value, func, name, file=False)
        if not folder.is_dir():
            raise AnnotationInputError(
                f"{func}: `{name}` must be 'stereo', 'sparse' or a folder of depth maps; "
                f"{str(folder)!r} is not a directory"
            )
        return folder
    raise InvalidArgumentError(
        f"{func}: `{name}` must be 'stereo', 'sparse' or a folder of depth maps; got "
        f"{type(value).__name__} {value!r}"
    )


def dense_depth(
    scene: SceneImages,
    depth: str | Path = "stereo",
    *,
    settings: DepthSettings | None = None,
    executor: ExecutorLike = "serial",
    n_workers: int | None = None,
    progress: bool = False,
    on_progress: ProgressFn | None = None,
) -> DepthMaps | None:
    """The dense depth of a scene, as the ``depth`` option of the annotation asks.

    Parameters
    ----------
    scene : SceneImages
        The scene.
    depth : {"stereo", "sparse"} or path
        ``"stereo"`` (the paper's dense depth, the default): frames that already carry a
        depth map (a synthetic scene's rendered one) keep it, the others get
        :func:`~symplane.annotate.stereo_depth`. ``"sparse"``: no dense depth (None). A folder:
        :func:`read_depth_folder`, aligned to the SfM points.
    settings : DepthSettings, optional
        For stereo.
    executor, n_workers, progress, on_progress
        For stereo, as :func:`~symplane.annotate.stereo_depth`.

    Returns
    -------
    DepthMaps or None
        ``source`` ``"stereo"``, ``"given"`` (every frame had its own map) or ``"folder"``;
        None for ``"sparse"``.

    Raises
    ------
    AnnotationInputError
        If ``depth`` names no directory, or as :func:`read_depth_folder`.
    FileFormatError
        As :func:`read_depth_folder`.
    InvalidArgumentError
        On a bad option.

    Shapes
    ------
    - one map per frame

    Examples
    --------
    >>> from symplane.annotate import Frame
    >>> f = Frame("a", np.eye(3), np.eye(4), 2, 2, depth=np.full((2, 2), 3.0))
    >>> d = dense_depth(SceneImages([f], np.zeros((0, 3))))
    >>> d.source, d.records[0].source, d.records[0].coverage
    ('given', 'given', 1.0)
    >>> dense_depth(SceneImages([f], np.zeros((0, 3))), "sparse") is None
    True
    """
    func = "dense_depth"
    check_instance(scene, SceneImages, func, name="scene")
    choice = check_depth_option(depth, func)
    if settings is not None:
        check_instance(settings, DepthSettings, func, name="settings")
    check_executor(executor, func)
    check_workers(n_workers, func)
    if choice == "sparse":
        return None
    if isinstance(choice, Path):
        return read_depth_folder(choice, scene)
    missing = [i for i, f in enumerate(scene.frames) if f.depth is None]
    given = {i: _given(f) for i, f in enumerate(scene.frames) if f.depth is not None}
    if not missing:
        return DepthMaps("given", [g[0] for g in given.values()], [g[1] for g in given.values()])
    st = stereo_depth(
        scene,
        settings=settings,
        frames=missing,
        executor=executor,
        n_workers=n_workers,
        progress=progress,
        on_progress=on_progress,
    )
    maps = [given[i][0] if i in given else st.maps[i] for i in range(len(scene.frames))]
    records = [given[i][1] if i in given else st.records[i] for i in range(len(scene.frames))]
    return DepthMaps("stereo", maps, records, st.settings)


def _given(frame: Frame) -> tuple[npt.NDArray[np.float32], DepthRecord]:
    z = np.asarray(frame.depth, dtype=np.float64)
    ok = np.isfinite(z) & (z > 0)
    if frame.valid is not None:
        ok &= np.asarray(frame.valid, dtype=bool)
    m = np.where(ok, z, 0.0).astype(np.float32)
    size = (int(m.shape[0]), int(m.shape[1]))
    return m, DepthRecord(frame.name, "given", size, float(ok.mean()) if ok.size else 0.0)
