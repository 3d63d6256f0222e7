r"""Pinhole cameras in one place: the :class:`Camera` model, poses, (un)projection, image flips.

:class:`Camera` bundles ``K``, ``cam_from_world`` and the image size, validated once. Its methods,
the functions below, the renderer, the annotation frames and :mod:`symplane.visibility` share one
implementation of each piece of maths (pose inversion, projection, unprojection).

Conventions
-----------
- **Camera frame** (OpenCV): x right, y down, z forward.
- **Pose**: ``cam_from_world`` is a rigid ``(4, 4)`` (or ``(3, 4)``) matrix with
  :math:`x_{cam} = R\,x_{world} + t` (column vectors). The camera centre is :math:`-R^\top t`.
- **Pixels** (OpenCV): pixel ``(u, v)`` is column ``u``, row ``v``, and the *centre* of the
  top-left pixel is ``(0, 0)``; ``K`` maps camera points to these coordinates,
  :math:`[u, v, 1]^\top \propto K x_{cam}`.
- **COLMAP** puts the centre of the top-left pixel at ``(0.5, 0.5)``: a COLMAP keypoint or
  principal point is converted to OpenCV by subtracting 0.5 (:func:`colmap_to_opencv_pixels`).
- **Depth** is the z coordinate in the camera frame (not the distance along the ray); a depth
  that is not finite or not positive is invalid.
- **Horizontal flip** of an image of width ``W``: the pixel with centre ``u`` moves to
  ``W - 1 - u`` in OpenCV's convention (``W - u`` in COLMAP's), ``v`` is unchanged. The flipped
  image is an ordinary pinhole image with intrinsics :math:`K' = F K D` and the improper pose
  :math:`D\,[R \mid t]`, where :math:`F` is the pixel flip and :math:`D = \mathrm{diag}(-1, 1, 1)`
  (:func:`flip_camera`).

Everything here is host numpy in float64, except :func:`flip_pixels`, which also maps torch
tensors to tensors. The package's modules: ``_camera`` (the model, poses, projection),
``_flips`` (image flips and pixel conventions), ``_planes`` (planes seen by a camera) and
``_pinhole`` (the unchecked pinhole kernels that the renderer and the visibility test share).
"""

from ._camera import (
    Camera,
    PointMap,
    Projection,
    camera_center,
    intrinsics_matrix,
    invert_pose,
    project_points,
    scale_intrinsics,
    unproject_depth,
    unproject_pixels,
)
from ._flips import (
    PixelConvention,
    colmap_to_opencv_pixels,
    flip_camera,
    flip_image,
    flip_intrinsics,
    flip_pixels,
    opencv_to_colmap_pixels,
)
from ._planes import plane_extent, project_plane

__all__ = [
    "Camera",
    "PixelConvention",
    "PointMap",
    "Projection",
    "camera_center",
    "colmap_to_opencv_pixels",
    "flip_camera",
    "flip_image",
    "flip_intrinsics",
    "flip_pixels",
    "intrinsics_matrix",
    "invert_pose",
    "opencv_to_colmap_pixels",
    "plane_extent",
    "project_plane",
    "project_points",
    "scale_intrinsics",
    "unproject_depth",
    "unproject_pixels",
]
