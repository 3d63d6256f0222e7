"""COLMAP reconstructions as annotation input, and CPU structure from motion with pycolmap.

Both functions return a :class:`~symplane.annotate.scene.SceneImages` in the same layout as the
synthetic scenes: frames with ``K`` and an OpenCV ``cam_from_world`` (COLMAP's world-to-camera
convention is the same; only the pixel origin differs, so principal points and keypoints are
shifted by -0.5 to OpenCV's integer pixel centres), with sparse geometry (each image's
keypoints that carry a 3D point) instead of depth maps.

Distortion: COLMAP's default camera (``SIMPLE_RADIAL``) has a radial term, and on a few photos
it can be large (0.19 to 0.44 on the three Berlin photos: 8 to 11 % of the radius at the
corners). ``K`` is the pinhole part; the coefficients of the models OpenCV shares
(``SIMPLE_RADIAL``, ``RADIAL``, ``OPENCV``, ``FULL_OPENCV``) go to ``Frame.distortion``, which
dense depth, lifting from a depth map and visibility use. The fisheye, FOV and thin-prism models
have no OpenCV equivalent: their frames keep ``distortion = None`` (a pinhole approximation,
still exact for the sparse lifting, which looks up the nearest *observed* keypoint).

Tested with pycolmap 4.2 (``symplane[colmap]``), whose PyPI wheel runs SIFT extraction,
exhaustive matching and incremental mapping on the CPU.

:func:`load_scene_images` picks the source of a folder (a saved synthetic scene, photos with a
COLMAP model, or photos alone) the way ``symplane annotate`` does.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .._internal.checks import check_bool, check_callable, check_int, optional_int
from .._internal.io import check_path, inside, optional_path
from .._internal.optional import require
from ..camera import colmap_to_opencv_pixels
from ..errors import ArgumentTypeError
from ._colmap_files import check_model_files, check_reconstruction
from .scene import (
    AnnotationInputError,
    Frame,
    SceneImages,
    SparseGeometry,
    image_files,
    is_synthetic_folder,
    load_synthetic,
    read_image,
)

__all__ = ["load_scene_images", "read_colmap", "run_sfm"]

# COLMAP's options are C ints: a larger Python int does not convert.
_C_INT_MAX = 2**31 - 1
# The fewest pixels on the longer side COLMAP is asked to extract from (as SiftMatcher's
# working image, and annotate_many's bound).
_MIN_IMAGE_SIZE = 16
# What read_colmap reads from a reconstruction object (pycolmap.Reconstruction has them all).
_RECONSTRUCTION_FIELDS = ("images", "cameras", "points3D")


# COLMAP model -> the indices of its parameters that are OpenCV's (k1, k2, p1, p2, k3, k4, k5, k6),
# in that order (the rest stay 0). The pinhole models have none.
_OPENCV_DISTORTION = {
    "SIMPLE_PINHOLE": (),
    "PINHOLE": (),
    "SIMPLE_RADIAL": (3,),
    "RADIAL": (3, 4),
    "OPENCV": (4, 5, 6, 7),
    "FULL_OPENCV": (4, 5, 6, 7, 8, 9, 10, 11),
}


def _distortion(camera: Any) -> np.ndarray | None:
    """The camera's OpenCV distortion coefficients ``(8,)``, None for a pinhole (or other) model."""
    model = getattr(getattr(camera, "model", None), "name", str(getattr(camera, "model", "")))
    where = _OPENCV_DISTORTION.get(str(model), ())
    params = np.asarray(camera.params, dtype=np.float64)
    if not where or not np.any(params[list(where)]):
        return None
    out = np.zeros(8)
    out[: len(where)] = params[list(where)]
    return out


def _pose_matrix(image: Any) -> np.ndarray:
    pose = image.cam_from_world
    pose = pose() if callable(pose) else pose  # a method in pycolmap 4.x, an attribute before
    m = np.asarray(pose.matrix(), dtype=np.float64)
    out = np.eye(4)
    out[:3] = m[:3]
    return out


def read_colmap(
    reconstruction: str | Path | Any,
    image_dir: str | Path,
    *,
    min_registered: int = 2,
    n_images: int | None = None,
) -> SceneImages:
    """Convert a COLMAP reconstruction (a folder, or a ``pycolmap.Reconstruction``) to a scene.

    Parameters
    ----------
    reconstruction : str, Path or pycolmap.Reconstruction
        A sparse model folder (``cameras.bin``/``images.bin``/``points3D.bin`` or ``.txt``) or
        a reconstruction object.
    image_dir : str or Path
        The folder the image names are relative to.
    min_registered : int
        Fewest registered images accepted.
    n_images : int, optional
        Number of input images, reported in the error message when too few registered.

    Returns
    -------
    SceneImages
        ``source = "colmap"``; ``points``/``colors`` are the 3D points; ``metadata`` has
        ``n_registered``, ``n_points`` and ``mean_reprojection_error``.

    Raises
    ------
    AnnotationInputError
        If the folder holds no reconstruction, or fewer than ``min_registered`` images are
        registered (or, for a reconstruction object, it holds what a file may not, below).
    FileFormatError
        If a file of the model is malformed: a binary file that is truncated, has trailing
        bytes or declares more records than it holds, an unknown camera model, an image name
        that is not UTF-8 or leads outside ``image_dir``, a NaN or infinite point, camera
        parameter or pose, a focal length that is not positive, an image larger than
        :data:`symplane.errors.MAX_IMAGE_PIXELS`, a pose that is not rigid, or a file that is
        not a regular file inside the model folder (checked before pycolmap reads it, see
        :mod:`symplane.annotate._colmap_files`).
    InvalidArgumentError
        If a path is not a path, ``reconstruction`` neither a path nor a reconstruction
        (:class:`ArgumentTypeError`), or ``min_registered`` / ``n_images`` not integers >= 1 / 0.
    ImportError
        Without pycolmap.

    Shapes
    ------
    - ``points``: ``(P, 3)``; per frame ``sparse.uv``: ``(N, 2)``

    Examples
    --------
    >>> pycolmap = __import__("pytest").importorskip("pycolmap")
    >>> import tempfile
    >>> read_colmap(tempfile.mkdtemp(), ".")
    Traceback (most recent call last):
    ...
    symplane.errors.AnnotationInputError: read_colmap: ... holds no COLMAP ...
    """
    func = "read_colmap"
    root = check_path(image_dir, func, "image_dir", file=False)
    check_int(min_registered, func, "min_registered", low=1)
    optional_int(n_images, func, "n_images", low=0)
    pycolmap = require("pycolmap", func)
    if isinstance(reconstruction, (str, os.PathLike)):
        folder = check_path(reconstruction, func, "reconstruction", file=False)
        if not any((folder / f"images.{ext}").is_file() for ext in ("bin", "txt")):
            raise AnnotationInputError(
                f"{func}: {str(folder)!r} holds no COLMAP reconstruction (images.bin/.txt)"
            )
        check_model_files(folder, func)  # before pycolmap trusts a count or a length
        try:
            rec = pycolmap.Reconstruction(str(folder))
        except Exception as err:  # pycolmap raises its own runtime errors
            raise AnnotationInputError(f"{func}: cannot read {str(folder)!r}: {err}") from err
        check_reconstruction(rec, repr(str(folder)), from_files=True)
    else:
        rec = _reconstruction_object(reconstruction, func)
        check_reconstruction(rec, "`reconstruction`", from_files=False)
    regs = [img for _, img in sorted(rec.images.items()) if img.has_pose]
    total = n_images if n_images is not None else len(rec.images)
    if len(regs) < min_registered:
        raise AnnotationInputError(
            f"{func}: only {len(regs)} of {total} images registered in the reconstruction; "
            f"need at least {min_registered}"
        )
    point_index: dict[int, int] = {}
    xyz: list[np.ndarray] = []
    rgb: list[np.ndarray] = []
    for pid, p in sorted(rec.points3D.items()):
        point_index[int(pid)] = len(xyz)
        xyz.append(np.asarray(p.xyz, dtype=np.float64))
        rgb.append(np.asarray(p.color, dtype=np.uint8))
    points = np.array(xyz).reshape(-1, 3)
    colors = np.array(rgb, dtype=np.uint8).reshape(-1, 3)
    frames = []
    for img in regs:
        cam = rec.cameras[img.camera_id]
        # COLMAP pixel centres sit at +0.5: shift the principal point to OpenCV's convention.
        k = np.asarray(cam.calibration_matrix(), dtype=np.float64).copy()
        k[:2, 2] = colmap_to_opencv_pixels(k[:2, 2])
        uv, ids = [], []
        for p2 in img.points2D:
            if p2.has_point3D():
                uv.append(np.asarray(p2.xy, dtype=np.float64) - 0.5)
                ids.append(int(p2.point3D_id))
        ids_a = np.array(ids, dtype=np.int64)
        sparse = SparseGeometry(
            np.array(uv).reshape(-1, 2),
            points[[point_index[i] for i in ids]].reshape(-1, 3),
            ids_a,
        )
        frames.append(
            Frame(
                name=str(img.name),
                K=k,
                cam_from_world=_pose_matrix(img),
                width=int(cam.width),
                height=int(cam.height),
                path=inside(root, str(img.name), func, source=f"COLMAP image {int(img.image_id)}"),
                sparse=sparse,
                distortion=_distortion(cam),
            )
        )
    errors = [float(p.error) for p in rec.points3D.values()]
    meta = {
        "n_images": int(total),
        "n_registered": len(regs),
        "n_points": len(points),
        "mean_reprojection_error": float(np.mean(errors)) if errors else float("nan"),
    }
    return SceneImages(frames, points, colors, "colmap", None, meta)


def _reconstruction_object(value: Any, func: str) -> Any:
    """``value`` itself if it looks like a ``pycolmap.Reconstruction``."""
    missing = [a for a in _RECONSTRUCTION_FIELDS if not hasattr(value, a)]
    if missing:
        raise ArgumentTypeError(
            f"{func}: `reconstruction` must be a model folder (str or Path) or a "
            f"pycolmap.Reconstruction; got {type(value).__name__} {value!r}"
        )
    return value


def _check_sfm(func: str, max_image_size: Any, min_registered: Any, seed: Any) -> None:
    """The options :func:`run_sfm` and :func:`load_scene_images` share."""
    check_int(max_image_size, func, "max_image_size", low=_MIN_IMAGE_SIZE, high=_C_INT_MAX)
    check_int(min_registered, func, "min_registered", low=1)
    check_int(seed, func, "seed", low=0)


def run_sfm(
    image_dir: str | Path,
    work_dir: str | Path | None = None,
    *,
    max_image_size: int = 1600,
    max_num_features: int = 8192,
    num_threads: int = 2,
    single_camera: bool = False,
    min_registered: int = 2,
    verbose: bool = False,
    deterministic: bool = True,
    seed: int = 0,
) -> SceneImages:
    """Structure from motion on a folder of images with pycolmap on the CPU.

    SIFT extraction (images downscaled to ``max_image_size``), exhaustive matching and
    incremental mapping; the largest model is converted with :func:`read_colmap`. Every image
    is checked to be readable first, so a corrupt file gets a clear error instead of being
    silently skipped by COLMAP.

    **Deterministic mode** (the default): every random generator of COLMAP is seeded with
    ``seed`` (:func:`pycolmap.set_random_seed`, the two-view RANSAC and the mapper) and every
    step runs on one thread, so the same images give the same model, bit for bit, on every
    run. Both are needed: unseeded, COLMAP draws new seeds on every run; seeded but with two
    threads, two runs on the same photos still gave different models (its thread pools hand
    work, and per-thread random generators, to whichever thread is free first).
    ``deterministic=False`` uses ``num_threads`` threads and COLMAP's own seeding instead:
    faster on many cores, but the model (and so the planes) may vary from run to run.

    Parameters
    ----------
    image_dir : str or Path
        Folder of images.
    work_dir : str or Path, optional
        Where ``database.db`` and ``sparse/`` go (a temporary folder, removed afterwards, when
        omitted).
    max_image_size : int
        Longest side used by feature extraction.
    max_num_features : int
        SIFT features per image.
    num_threads : int
        Threads of extraction, matching and mapping when ``deterministic`` is False.
    single_camera : bool
        Assume one camera for all images.
    min_registered : int
        Fewest registered images accepted (default 2).
    verbose : bool
        Keep COLMAP's informational log lines (off by default: warnings and errors only).
    deterministic : bool
        Seeded, single-threaded COLMAP (see above).
    seed : int
        The seed of deterministic mode (``>= 0``).

    Returns
    -------
    SceneImages
        As :func:`read_colmap`, with ``metadata["work_dir"]`` when kept. The temporary folder
        (no ``work_dir``) is removed however the call ends, on ``KeyboardInterrupt`` too.

    Raises
    ------
    AnnotationInputError
        On an empty folder, an unreadable image, no reconstruction or too few registered
        images.
    InvalidArgumentError
        On a bad option (checked before COLMAP starts): a path that is not one, a non-integer
        or out-of-range size, count or seed (``max_image_size >= 16``), a non-bool flag.
    ImportError
        Without pycolmap or OpenCV.

    Shapes
    ------
    - as :func:`read_colmap`

    Examples
    --------
    >>> _ = __import__("pytest").importorskip("pycolmap")
    >>> import tempfile
    >>> run_sfm(tempfile.mkdtemp())
    Traceback (most recent call last):
    ...
    symplane.errors.AnnotationInputError: run_sfm: ... holds no image files ...
    """
    func = "run_sfm"
    image_dir = check_path(image_dir, func, "image_dir", file=False)
    work_dir = optional_path(work_dir, func, "work_dir", file=False)
    _check_sfm(func, max_image_size, min_registered, seed=seed)
    check_int(seed, func, "seed", high=_C_INT_MAX)  # COLMAP's seeds are C ints too
    check_int(max_num_features, func, "max_num_features", low=1, high=_C_INT_MAX)
    check_int(num_threads, func, "num_threads", low=1, high=_C_INT_MAX)
    for flag, value in (("single_camera", single_camera), ("verbose", verbose)):
        check_bool(value, func, flag)
    threads = 1 if check_bool(deterministic, func, "deterministic") else num_threads
    images = image_files(image_dir, func, "image_dir")
    pycolmap = require("pycolmap", func)
    for p in images:
        read_image(p)  # raises AnnotationInputError on an unreadable file
    tmp: str | None = None
    log = getattr(pycolmap, "logging", None)
    old_level = getattr(log, "minloglevel", None)
    # Everything from here on is undone in ``finally``, on an interrupt too (KeyboardInterrupt,
    # or SIGTERM turned into one by the command line): our temporary folder is removed, a
    # ``work_dir`` the caller named is kept.
    try:
        if log is not None and old_level is not None and not verbose:
            log.minloglevel = 1  # glog: 0 info, 1 warning; COLMAP's progress lines are info
        if work_dir is None:
            tmp = tempfile.mkdtemp(prefix="symplane-sfm-")
            work = Path(tmp)
        else:
            work = Path(work_dir)
            work.mkdir(parents=True, exist_ok=True)
        db = work / "database.db"
        if db.exists():
            db.unlink()
        out = work / "sparse"
        out.mkdir(exist_ok=True)
        ext, match, verify, opts = _sfm_options(
            pycolmap,
            max_image_size,
            max_num_features,
            threads=threads,
            seed=seed if deterministic else None,
        )
        mode = pycolmap.CameraMode.SINGLE if single_camera else pycolmap.CameraMode.AUTO
        pycolmap.extract_features(
            str(db),
            str(image_dir),
            image_names=[p.name for p in images],
            camera_mode=mode,
            extraction_options=ext,
            device=pycolmap.Device.cpu,
        )
        pycolmap.match_exhaustive(
            str(db),
            matching_options=match,
            verification_options=verify,
            device=pycolmap.Device.cpu,
        )
        recs = pycolmap.incremental_mapping(str(db), str(image_dir), str(out), options=opts)
        if not recs:
            raise AnnotationInputError(
                f"{func}: COLMAP registered none of the {len(images)} images in "
                f"{str(image_dir)!r} (not enough overlap or texture)"
            )
        best = max(recs.values(), key=lambda r: r.num_reg_images())
        scene = read_colmap(best, image_dir, min_registered=min_registered, n_images=len(images))
        if tmp is None:
            scene.metadata["work_dir"] = str(work)
        return scene
    finally:
        if log is not None and old_level is not None:
            log.minloglevel = old_level
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)


def _sfm_options(
    pycolmap: Any, max_image_size: int, max_num_features: int, threads: int, seed: int | None
) -> tuple[Any, Any, Any, Any]:
    """The options of extraction, matching, verification and mapping; ``seed`` None: COLMAP's."""
    ext = pycolmap.FeatureExtractionOptions()
    ext.max_image_size = int(max_image_size)
    ext.num_threads = threads
    ext.sift.max_num_features = int(max_num_features)
    match = pycolmap.FeatureMatchingOptions()
    match.num_threads = threads
    verify = pycolmap.TwoViewGeometryOptions()
    opts = pycolmap.IncrementalPipelineOptions()
    opts.num_threads = threads
    opts.mapper.num_threads = threads
    if seed is not None:
        # The global generator (used where no option reaches), then each stochastic step's.
        pycolmap.set_random_seed(seed)
        verify.ransac.random_seed = seed
        opts.random_seed = seed
        opts.mapper.random_seed = seed
        opts.triangulation.random_seed = seed
    return ext, match, verify, opts


def load_scene_images(
    folder: str | Path,
    *,
    reconstruction: str | Path | None = None,
    work_dir: str | Path | None = None,
    max_image_size: int = 1600,
    min_registered: int = 2,
    log: Callable[[str], None] | None = None,
    deterministic: bool = True,
    seed: int = 0,
) -> SceneImages:
    """A folder as a scene to annotate: a saved synthetic scene, or photos and their cameras.

    - A folder with a ``scene.json`` is a saved synthetic scene: its depth maps and cameras are
      used (:func:`~symplane.annotate.load_synthetic`), ``reconstruction`` is ignored.
    - Otherwise the folder holds photos (:func:`~symplane.annotate.list_images`). Their cameras
      and sparse points come from the COLMAP model in ``reconstruction``
      (:func:`read_colmap`), or from structure from motion on the CPU (:func:`run_sfm`). Every
      registered image is then read once, so an unreadable file or one whose size differs from
      its camera's fails here rather than in the middle of the annotation.

    This is what ``symplane annotate IMAGES_DIR [--reconstruction DIR]`` does before annotating.

    Parameters
    ----------
    folder : str or Path
        The synthetic scene folder, or the folder of photos.
    reconstruction : str or Path, optional
        A COLMAP sparse model of the photos (``cameras``/``images``/``points3D``).
    work_dir : str or Path, optional
        Keep the SfM database and model here (default: a temporary folder).
    max_image_size : int
        Longest image side used by the SfM feature extraction.
    min_registered : int
        Fewest registered photos accepted.
    log : callable, optional
        Called with a one-line progress message before each slow step and with the
        registration summary.
    deterministic, seed : bool, int
        Structure from motion in :func:`run_sfm`'s deterministic mode (the default), seeded
        with ``seed``.

    Returns
    -------
    SceneImages
        ``source`` is ``"synthetic"`` or ``"colmap"``; photo scenes have ``metadata`` with
        ``n_images``, ``n_registered`` and ``n_points``.

    Raises
    ------
    AnnotationInputError
        If the folder is missing or holds no images, an image cannot be read, the model cannot
        be read, or fewer than ``min_registered`` photos are registered.
    InvalidArgumentError
        On a bad option, before anything slow: as :func:`run_sfm`, and a ``log`` that cannot
        be called.
    ImportError
        For photos, without pycolmap or OpenCV.

    Shapes
    ------
    - as :func:`~symplane.annotate.load_synthetic` or :func:`read_colmap`

    Examples
    --------
    >>> load_scene_images("no/such/folder")
    Traceback (most recent call last):
    ...
    symplane.errors.AnnotationInputError: load_scene_images: 'no/such/folder' is not a \
directory (`folder`)

    A saved synthetic scene needs no reconstruction:

    >>> pytest = __import__("pytest"); _ = pytest.importorskip("trimesh")
    >>> import tempfile
    >>> from symplane.synthetic import make_scene, render_views, save_scene
    >>> scene = make_scene("facade", seed=0)
    >>> root = save_scene(tempfile.mkdtemp() + "/f", scene, render_views(scene, 2, size=16, seed=0))
    >>> s = load_scene_images(root, log=lambda msg: print(msg.split()[:3]))
    ['reading', 'synthetic', 'scene']
    >>> s.source, len(s)
    ('synthetic', 2)
    """
    func = "load_scene_images"
    root = check_path(folder, func, "folder", file=False)
    reconstruction = optional_path(reconstruction, func, "reconstruction", file=False)
    work_dir = optional_path(work_dir, func, "work_dir", file=False)
    _check_sfm(func, max_image_size, min_registered, seed=seed)
    check_bool(deterministic, func, "deterministic")
    say = _quiet if log is None else check_callable(log, func, "log")
    if is_synthetic_folder(root):
        say(f"reading synthetic scene {root}")
        return load_synthetic(root)
    names = image_files(root, func, "folder")
    if reconstruction is not None:
        say(f"reading COLMAP model {reconstruction}")
        scene = read_colmap(
            reconstruction, root, min_registered=min_registered, n_images=len(names)
        )
    else:
        say(f"structure from motion on {len(names)} images (pycolmap, CPU)")
        scene = run_sfm(
            root,
            work_dir,
            max_image_size=max_image_size,
            min_registered=min_registered,
            deterministic=deterministic,
            seed=seed,
        )
    for f in scene.frames:
        f.load_image()  # every registered image must be readable and of its camera's size
    meta = scene.metadata
    say(f"registered {meta['n_registered']}/{meta['n_images']} images, {meta['n_points']} points")
    return scene


def _quiet(message: str) -> None:
    """The default ``log`` of :func:`load_scene_images`: say nothing."""
