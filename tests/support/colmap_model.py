"""A small COLMAP model written by pycolmap, for the tests of ``read_colmap`` and its fuzzing.

Two 64x48 PNG photos in ``images/`` and a binary model of them in ``sparse/`` (``cameras``,
``images``, ``points3D``, ``rigs`` and ``frames``, COLMAP 3.12+ layout): one SIMPLE_RADIAL
camera, two registered images with a few keypoints each, and 12 triangulated points seen by
both. Only pycolmap and the standard library are needed (the photos are written by symplane's
PNG writer).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

N_POINTS = 12
SIZE = (48, 64)  # height, width


def write_model(base: Path) -> tuple[Path, Path]:
    """``(images folder, model folder)`` of a fresh model under ``base``."""
    import pycolmap

    from symplane.synthetic import write_png

    images = base / "images"
    model = base / "sparse"
    images.mkdir(parents=True)
    model.mkdir(parents=True)
    rng = np.random.default_rng(0)
    h, w = SIZE
    for name in ("a.png", "b.png"):
        write_png(images / name, rng.integers(0, 255, (h, w, 3), dtype=np.uint8))
    rec = pycolmap.Reconstruction()
    cam = pycolmap.Camera.create_from_model_id(1, pycolmap.CameraModelId.SIMPLE_RADIAL, 60.0, w, h)
    rec.add_camera_with_trivial_rig(cam)
    xyz = rng.normal(size=(N_POINTS, 3)) * 0.5 + [0.0, 0.0, 4.0]
    poses = [np.eye(3, 4), np.hstack([np.eye(3), [[-0.5], [0.0], [0.0]]])]
    for image_id, (name, pose) in enumerate(zip(("a.png", "b.png"), poses, strict=True), 1):
        cam_pts = xyz @ pose[:, :3].T + pose[:, 3]
        uv = cam_pts[:, :2] / cam_pts[:, 2:] * 60.0 + [w / 2, h / 2]
        img = pycolmap.Image(name=name, keypoints=uv, camera_id=1, image_id=image_id)
        rigid = pycolmap.Rigid3d(pycolmap.Rotation3d(pose[:, :3]), pose[:, 3])
        rec.add_image_with_trivial_frame(img, rigid)
    for j in range(N_POINTS):
        track = pycolmap.Track()
        track.add_element(1, j)
        track.add_element(2, j)
        rec.add_point3D(xyz[j], track, np.array([200, 100, 50], np.uint8))
    rec.write_binary(str(model))
    return images, model
