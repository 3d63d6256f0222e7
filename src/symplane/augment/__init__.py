r"""Training-sample augmentation that keeps image, geometry and symmetry planes consistent.

ArchSym (Suppl. A.1) trains with a random centre crop, a random horizontal flip and colour
jitter. For a symmetry detector a training sample is an image *and* its camera-frame geometry: a
point map, a validity mask, the symmetry planes, their visibility and the intrinsics
(:class:`DetectionSample`). Every transform here changes all of them together, so that the
signed-distance targets computed from the transformed sample are the transformed targets.

Conventions: OpenCV camera frame (x right, y down, z forward), planes
:math:`n \cdot x + d = 0` with unit normals, pixel centres at integer coordinates (``u`` is the
column index), see :mod:`symplane.camera`.

Why the flip maps :math:`(n_x, n_y, n_z, d)` to :math:`(-n_x, n_y, n_z, d)`
-------------------------------------------------------------------------------------------
Let :math:`D = \mathrm{diag}(-1, 1, 1)` be the mirror through the camera's ``yz`` plane and
:math:`F` the pixel flip :math:`u \mapsto W - 1 - u`. A camera point :math:`x` projects to
:math:`\pi(K x)`; with :math:`K' = F K D` (:func:`symplane.camera.flip_intrinsics`) the mirrored
point :math:`x' = D x` projects to :math:`\pi(K' x') = \pi(F K D D x) = F\,\pi(K x)`, since
:math:`D^2 = I` and :math:`F` is affine with last row :math:`(0, 0, 1)`. So the left-right
flipped photo, with its mirrored principal point, is exactly the image of the mirrored world
:math:`\{D x\}`, and the flipped point map holds :math:`D x` at the flipped pixel: the ``x``
coordinate changes sign.

A plane :math:`\{x : n \cdot x + d = 0\}` is mapped by :math:`D` to
:math:`\{y : n \cdot (D y) + d = 0\} = \{y : (D n) \cdot y + d = 0\}` (as :math:`D^\top = D^{-1}
= D`), so :math:`n' = D n = (-n_x, n_y, n_z)` (still a unit vector) and :math:`d' = d`. A
symmetry of the world, the reflection :math:`S` about a plane, becomes the symmetry
:math:`D S D` of the mirrored world, the reflection about the mirrored plane, so symmetry planes
stay symmetry planes.

Why the targets commute with the flip
-------------------------------------
At the flipped pixel :math:`W - 1 - u` the signed distance of the flipped sample is

.. math:: n' \cdot x' + d' = (D n)^\top (D x) + d = n^\top D^\top D\, x + d = n \cdot x + d,

the original signed distance at pixel :math:`u`. Signed-distance maps (:func:`symplane.sdf_map`)
of the flipped sample are therefore the original maps flipped left-right, and so are the
self-consistent targets of :func:`symplane.sdf_targets` when the predicted point map is flipped
the same way (the aligning similarity :math:`(s, R, t)` becomes :math:`(s, D R D, D t)`, still a
proper rotation). Flipping twice gives the sample back exactly (``hflip(hflip(s))`` equals ``s``
field by field; for ``K`` this holds whenever ``W - 1 - cx`` is exact in floating point, as it is
for every principal point near the image centre). The visibility of a plane is unchanged: the
signed distances move with their pixels and the central crop of the visibility test is
symmetric.

Cropping and resizing
---------------------
A centre crop keeps points and planes (they are in the camera frame, which does not move) and
shifts the principal point by the crop origin: :math:`c_x' = c_x - c_0`, :math:`c_y' = c_y -
r_0`. :func:`fit_size` brings a sample to a backbone's input size (sides multiples of VGGT's
14-pixel patch, :data:`PATCH_SIZE`) by a resize that keeps the aspect ratio followed by such a
crop. Resizing maps pixel centres as :math:`u' = (u + 0.5) s - 0.5`
(:func:`symplane.camera.scale_intrinsics`); the image is resampled bilinearly, the point map and
mask by nearest neighbour, so that no point is blended across a depth edge.

Backends: ``image``, ``points`` and ``valid`` may be numpy arrays or torch tensors (all three of
one kind) and come back as the same kind, on the same device. :func:`hflip` and
:func:`center_crop` run on the tensors' device; :func:`resize`, :func:`color_jitter`,
:func:`normalize_scale` and the visibility update compute on the host in numpy and convert back.
Planes, visibility and intrinsics are always numpy. Nothing here is differentiable or meant to
be: these are data-loading transforms.
"""

from ._photometric import color_jitter, normalize_scale
from ._sample import DetectionSample
from ._transforms import (
    PATCH_SIZE,
    augment,
    center_crop,
    fit_size,
    hflip,
    patch_size,
    random_center_crop,
    resize,
)

__all__ = [
    "PATCH_SIZE",
    "DetectionSample",
    "augment",
    "center_crop",
    "color_jitter",
    "fit_size",
    "hflip",
    "normalize_scale",
    "patch_size",
    "random_center_crop",
    "resize",
]
