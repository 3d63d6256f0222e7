"""COLMAP models checked before and after pycolmap reads them.

pycolmap trusts its files: a count it reads is a loop bound and a ``reserve`` (``2**62`` points
allocate until the process dies), a read past the end of a truncated file returns garbage
instead of failing (an ``images.bin`` cut by one byte gave a ``KeyError`` later, a truncated
``frames.bin`` looped for minutes), a name without its terminating NUL is read forever, and
NaN coordinates pass. So, before pycolmap opens a binary model, :func:`check_model_files`
walks every file of it with the layout of COLMAP's ``reconstruction_io_binary.cc``
(little-endian; ``cameras.bin``, ``images.bin``, ``points3D.bin``, ``rigs.bin``,
``frames.bin``): each count must fit in the bytes that remain, each record must be complete,
nothing may follow the last one, numbers must be finite, camera models known and image names
UTF-8. After reading (binary, text, or a ``pycolmap.Reconstruction`` object),
:func:`check_reconstruction` checks what the pipeline relies on: finite points, cameras with
positive finite focal lengths and a size within :data:`symplane.errors.MAX_IMAGE_PIXELS`, and
finite rigid poses. Every refusal is a :class:`~symplane.errors.FileFormatError` naming the
file and the record (for an object, an :class:`~symplane.errors.AnnotationInputError` naming
``reconstruction``).

Every file of the model must be a regular file inside the model folder (no FIFO, which would
block the reader, and no link leading out of the folder).
"""

from __future__ import annotations

import math
import mmap
import os
import stat
import struct
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from .._internal.io import check_image_size, within
from ..camera._pinhole import check_rigid_pose
from ..errors import AnnotationInputError, FileFormatError, SymplaneError

__all__ = ["MODEL_FILES", "check_model_files", "check_reconstruction"]

#: The files of a COLMAP model, without their suffix (``rigs`` and ``frames`` since COLMAP 3.12).
MODEL_FILES = ("cameras", "images", "points3D", "rigs", "frames")

# Camera model id -> number of parameters, as COLMAP's camera_models.h (models 0-17).
_MODEL_PARAMS = {
    0: 3,  # SIMPLE_PINHOLE
    1: 4,  # PINHOLE
    2: 4,  # SIMPLE_RADIAL
    3: 5,  # RADIAL
    4: 8,  # OPENCV
    5: 8,  # OPENCV_FISHEYE
    6: 12,  # FULL_OPENCV
    7: 5,  # FOV
    8: 4,  # SIMPLE_RADIAL_FISHEYE
    9: 5,  # RADIAL_FISHEYE
    10: 12,  # THIN_PRISM_FISHEYE
    11: 16,  # RAD_TAN_THIN_PRISM_FISHEYE
    12: 4,  # SIMPLE_DIVISION
    13: 5,  # DIVISION
    14: 3,  # SIMPLE_FISHEYE
    15: 4,  # FISHEYE
    16: 6,  # EUCM
    17: 2,  # EQUIRECTANGULAR
}
_POINT2D = np.dtype([("xy", "<f8", 2), ("point3D_id", "<u8")])


class _Reader:
    """Sequential little-endian reads of one file, each checked against its length."""

    def __init__(self, data: Any, where: str) -> None:
        self.data, self.where, self.pos = data, where, 0

    def fail(self, message: str) -> NoReturn:
        raise FileFormatError(f"{self.where} {message}")

    def remaining(self) -> int:
        return len(self.data) - self.pos

    def take(self, fmt: str, what: str) -> tuple[Any, ...]:
        size = struct.calcsize(fmt)
        if self.remaining() < size:
            self.fail(
                f"is truncated: {what} needs {size} bytes at byte {self.pos}, "
                f"{self.remaining()} remain"
            )
        out = struct.unpack_from(fmt, self.data, self.pos)
        self.pos += size
        return out

    def count(self, what: str, least: int, record: str) -> int:
        """A uint64 count of records of at least ``least`` bytes each, that fits the file."""
        (n,) = self.take("<Q", f"the number of {what}")
        if n * least > self.remaining():
            self.fail(
                f"declares {n} {what} ({record}) of at least {least} bytes each, but only "
                f"{self.remaining()} bytes follow: truncated or corrupt"
            )
        return int(n)

    def skip(self, n: int, size: int, what: str) -> None:
        if n * size > self.remaining():
            self.fail(
                f"declares {n} {what} of {size} bytes, but only {self.remaining()} bytes follow"
            )
        self.pos += n * size

    def finite(self, values: tuple[float, ...], what: str) -> None:
        if not all(math.isfinite(v) for v in values):
            self.fail(f"has non-finite {what}: {list(values)}")

    def end(self) -> None:
        if self.remaining():
            self.fail(f"has {self.remaining()} bytes after its last record")


def _cameras(r: _Reader) -> None:
    for _ in range(r.count("cameras", 24 + 8 * min(_MODEL_PARAMS.values()), "camera records")):
        cam_id, model, width, height = r.take("<IiQQ", "a camera record")
        if model not in _MODEL_PARAMS:
            r.fail(f"camera {cam_id} has the unknown camera model id {model}")
        check_image_size(int(height), int(width), f"{r.where} camera {cam_id}")
        params = r.take(f"<{_MODEL_PARAMS[model]}d", f"camera {cam_id}'s parameters")
        r.finite(params, f"parameters for camera {cam_id}")


def _images(r: _Reader) -> None:
    for _ in range(r.count("images", 64 + 1 + 8, "image records")):
        image_id, *pose, _cam = r.take("<I7dI", "an image record")
        r.finite(tuple(pose), f"pose (qw qx qy qz tx ty tz) for image {image_id}")
        if not any(pose[:4]):
            r.fail(f"has a zero rotation quaternion for image {image_id}")
        end = r.data.find(b"\0", r.pos)
        if end < 0:
            r.fail(f"is truncated: the name of image {image_id} has no terminating NUL")
        try:
            name = bytes(r.data[r.pos : end]).decode("utf-8")
        except UnicodeDecodeError as err:
            r.fail(f"has an image name that is not UTF-8 (image {image_id}: {err})")
        if not name:
            r.fail(f"has an empty name for image {image_id}")
        r.pos = end + 1
        (n,) = r.take("<Q", f"the number of 2D points of image {image_id}")
        if n * _POINT2D.itemsize > r.remaining():
            r.fail(
                f"declares {n} 2D points for image {image_id} ({_POINT2D.itemsize} bytes each), "
                f"but only {r.remaining()} bytes follow"
            )
        size = int(n) * _POINT2D.itemsize
        pts = np.frombuffer(r.data[r.pos : r.pos + size], _POINT2D)  # a copy: mmap stays free
        if not np.isfinite(pts["xy"]).all():
            r.fail(f"has non-finite 2D points in image {image_id}")
        r.pos += size


def _points(r: _Reader) -> None:
    for _ in range(r.count("points", 51, "3D point records")):
        pid, x, y, z, _r, _g, _b, error, track = r.take("<Q3d3BdQ", "a 3D point record")
        r.finite((x, y, z), f"xyz for 3D point {pid}")
        r.finite((error,), f"reprojection error for 3D point {pid}")
        r.skip(int(track), 8, f"track elements for 3D point {pid}")


def _rigs(r: _Reader) -> None:
    for _ in range(r.count("rigs", 8, "rig records")):
        rig_id, sensors = r.take("<II", "a rig record")
        if sensors:
            r.take("<iI", f"rig {rig_id}'s reference sensor")
        if (sensors - 1) * 9 > r.remaining() and sensors > 1:
            r.fail(f"declares {sensors} sensors for rig {rig_id}; the file is too short")
        for _ in range(max(0, sensors - 1)):
            _, _, has_pose = r.take("<iIB", f"a sensor of rig {rig_id}")
            if has_pose:
                r.finite(
                    r.take("<7d", f"a sensor pose of rig {rig_id}"), f"sensor pose in rig {rig_id}"
                )


def _frames(r: _Reader) -> None:
    for _ in range(r.count("frames", 68, "frame records")):
        frame_id, _rig, *pose, n_data = r.take("<II7dI", "a frame record")
        r.finite(tuple(pose), f"pose for frame {frame_id}")
        r.skip(int(n_data), 16, f"data ids for frame {frame_id}")


_WALKERS = {
    "cameras": _cameras,
    "images": _images,
    "points3D": _points,
    "rigs": _rigs,
    "frames": _frames,
}


@contextmanager
def _mapped(path: Path) -> Iterator[Any]:
    """The bytes of ``path`` (memory-mapped; an empty file is ``b""``)."""
    with open(path, "rb") as fh:
        if os.fstat(fh.fileno()).st_size == 0:
            yield b""
            return
        with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as data:
            yield data


def check_model_files(folder: Path, func: str) -> None:
    """Refuse a model whose files are not regular files inside ``folder``, or are malformed.

    Each binary file present is walked in full (see the module docstring) before pycolmap
    reads any of them; text files are checked to be regular files inside the folder.
    """
    for stem in MODEL_FILES:
        for ext in ("bin", "txt"):
            path = folder / f"{stem}.{ext}"
            try:
                mode = path.stat().st_mode
            except OSError:
                continue  # absent (or a dangling link): pycolmap reports what it lacks
            where = f"{func}: {str(path)!r}"
            within(folder, path, func)
            if not stat.S_ISREG(mode):
                raise FileFormatError(f"{where} is not a regular file")
            if ext == "bin":
                with _mapped(path) as data:
                    reader = _Reader(data, where)
                    _WALKERS[stem](reader)
                    reader.end()


def check_reconstruction(rec: Any, source: str, from_files: bool) -> None:
    """Refuse what the pipeline cannot use: NaN points, bad cameras, non-rigid poses.

    ``source`` names the model in messages (its folder, or ``reconstruction``);
    ``from_files`` chooses :class:`FileFormatError` (files) or :class:`AnnotationInputError`.
    """
    error = FileFormatError if from_files else AnnotationInputError
    try:
        _check(rec, source)
    except UnicodeDecodeError as err:  # a text model's name pycolmap cannot hand to Python
        raise error(f"read_colmap: {source}: an image name is not UTF-8 ({err})") from None
    except (FileFormatError, AnnotationInputError) as err:
        raise error(str(err)) from None


def _check(rec: Any, source: str) -> None:
    where = f"read_colmap: {source}:"
    for pid, p in rec.points3D.items():
        xyz = np.asarray(p.xyz, dtype=np.float64)
        if not np.isfinite(xyz).all():
            raise FileFormatError(f"{where} points3D: point {int(pid)} has xyz {xyz.tolist()}")
    used = {int(img.camera_id) for img in rec.images.values() if img.has_pose}
    for cid, cam in rec.cameras.items():
        if int(cid) not in used:
            continue
        params = np.asarray(cam.params, dtype=np.float64)
        k = np.asarray(cam.calibration_matrix(), dtype=np.float64)
        if not (np.isfinite(params).all() and k[0, 0] > 0 and k[1, 1] > 0):
            raise FileFormatError(
                f"{where} cameras: camera {int(cid)} must have finite parameters and positive "
                f"focal lengths; got params {params.tolist()}"
            )
        check_image_size(int(cam.height), int(cam.width), f"{where} cameras: camera {int(cid)}")
    for iid, img in rec.images.items():
        if not img.has_pose:
            continue
        name = str(img.name)
        if int(img.camera_id) not in {int(c) for c in rec.cameras}:
            raise FileFormatError(
                f"{where} images: image {int(iid)} ({name!r}) refers to the missing camera "
                f"{int(img.camera_id)}"
            )
        pose = img.cam_from_world
        pose = pose() if callable(pose) else pose
        try:
            check_rigid_pose(np.asarray(pose.matrix(), dtype=np.float64), "read_colmap")
        except SymplaneError as err:
            raise FileFormatError(f"{where} images: image {int(iid)} ({name!r}): {err}") from None
