r"""Scene annotations: clustering candidate planes (exact DBSCAN), dihedral completion, rotations.

Set-level code: numpy or torch input is accepted, computed on the host in float64 and returned as
numpy (not differentiable; tensors are synchronised to the CPU). The symmetry groups
(:func:`complete_dihedral`, :func:`rotation_axes` and their result types) are implemented in a
module of their own and documented here.

**The neighbourhood** of :func:`cluster_planes` is exact: planes :math:`(n_i, d_i)` and
:math:`(n_j, d_j)` are neighbours iff, after aligning their signs so that
:math:`n_i\cdot n_j \ge 0`,

.. math:: \angle(n_i, n_j) \le \varepsilon_\theta \quad\text{and}\quad
          |d_i - d_j| \le \tau = \varepsilon_d\, s .

Each plane is stored as :math:`(x, t) = \pm(n, d)` with the sign that makes :math:`x\cdot u \ge 0`
for a fixed generic direction :math:`u`. With the chord :math:`c = 2\sin(\varepsilon_\theta/2)`
(:math:`2\sin(\theta/2)` increases on :math:`[0°, 180°]`), the test reads: for
:math:`\sigma = +1` or :math:`\sigma = -1`,

.. math:: \lVert x_i - \sigma x_j\rVert^2 \le c^2 \quad\text{and}\quad |t_i - \sigma t_j| \le \tau .

At most one :math:`\sigma` passes, since :math:`\lVert x_i - x_j\rVert^2 + \lVert x_i + x_j\rVert^2
= 4 > 2c^2` for :math:`\varepsilon_\theta < 90°`; and :math:`\sigma = -1` needs
:math:`(x_i + x_j)\cdot u \le c`, so :math:`x_i\cdot u \le c` and :math:`x_j\cdot u \le c`. So every
plane with :math:`x\cdot u \le c` also gets a mirrored copy :math:`(-x, -t)`, and among these
points (planes and copies) neighbours are exactly the pairs with
:math:`\lVert\Delta x\rVert \le c` and :math:`|\Delta t| \le \tau` (a cylinder, not a ball), at
most one point of each plane passing. The test is evaluated with the same float operations
everywhere, so every decision is the same as that of the pair-list algorithm used before.

**The grid** (after Gan & Tao, "DBSCAN Revisited", SIGMOD 2015). The points are sorted into
cells :math:`\lfloor x_k / h_x\rfloor` (:math:`k = 1, 2, 3`) and :math:`\lfloor t / h_t\rfloor` with

.. math:: h_x = (1 - 2^{-20})\,\frac{c}{\sqrt 3} - 2^{-48}, \qquad
          h_t = 2^{\lfloor \log_2 \tau\rfloor} \in (\tau/2, \tau] .

Any two points of one cell are neighbours, also in floating point.

- Offsets: :math:`t / h_t` is exact for a power of two, so both lie in one
  :math:`[m h_t, (m+1) h_t)` and :math:`|\Delta t| < h_t \le \tau`; rounding is monotone, so the
  computed difference is :math:`\le h_t` too, whatever the size of the offsets.
- Normals: :math:`|x_k| \le 1`, so :math:`\mathrm{fl}(x_k/h_x)` is within :math:`2^{-53}/h_x`
  cells of :math:`x_k/h_x`, and one cell gives :math:`|\Delta x_k| < h_x + 2^{-52} < h_x'` with
  :math:`h_x' = (1 - 2^{-20})\, c/\sqrt 3` (the :math:`2^{-48}` term). The rounding of the
  differences, squares and sums is a factor below :math:`1 + 8\cdot 2^{-53}`, which the relative
  margin :math:`2^{-20}` absorbs: the computed
  :math:`\lVert\Delta x\rVert^2 < 3 h_x'^2 (1 + 8\cdot 2^{-53}) \le \mathrm{fl}(c^2)`.
- For :math:`c \lesssim 10^{-14}`, where that :math:`h_x` would be below :math:`c/4`, :math:`h_x`
  is a power of two :math:`\le c/\sqrt 3` with :math:`3 h_x^2 \le \mathrm{fl}(c^2)`, which makes
  :math:`x_k/h_x` exact.

Conversely, neighbours lie at most :math:`\lceil c/h_x\rceil = 2` cells apart in each normal
coordinate (up to 4 for tiny :math:`c`) and 2 in offset (:math:`\tau/h_t < 2`).

**The algorithm.** Weights :math:`w`, threshold :math:`m` (``min_samples``).

1. Cells are the distinct keys; candidate cell pairs are those at most 2 cells apart in every
   coordinate (a KD-tree over the integer keys) whose points' bounding boxes come within
   :math:`c` and :math:`\tau` of each other.
2. Core points. A cell of total weight :math:`\ge m` is all core: each of its points has the
   whole cell in its neighbourhood (a copy speaks for its plane). For the other planes, the
   weight of the own cell and of each candidate cell whose box lies wholly within the plane's
   cylinder is added without tests; only if that is still short of :math:`m` are the points of
   the partially covered cells tested, in chunks, and their weights summed.
3. Clusters. The core points of one cell are connected (and a plane to its copy). Two
   candidate cells with core points are joined iff some core point of one neighbours some core
   point of the other. A witness is looked for among the first 4, then 32 core points of each
   cell, then among all of them by a dual-tree search (both cells' core points halved along
   every coordinate of their box, level by level: node pairs out of reach are dropped, a node
   pair wholly in reach is a witness, small ones are tested point by point), each round only for
   the cell pairs still in different components
   (:func:`scipy.sparse.csgraph.connected_components`). Clusters are numbered by their smallest
   core index.
4. Border points. A non-core plane with core neighbours joins the cluster of the nearest one
   in :math:`\max(\theta/\varepsilon_\theta, |\Delta d|/\tau)`, ties to the smallest index; the
   rest is noise.

No list of neighbour pairs is built: pairs are tested in chunks of at most :math:`2^{20}` and
reduced at once. A dense cluster costs time about linear in its size (heavy cells need no tests,
adjacent heavy cells a witness among few pairs, and two dense cells just out of reach of each
other their facing layers); the tests concentrate on light cells at the edges of clusters and
among outliers. Memory is linear in the number of planes plus the candidate cell pairs.

**Determinism.** The result is a function of the input values and their order only (no randomness,
no threads). Core points, noise and the clusters as sets of core points do not depend on the input
order (weighted sums up to rounding); a border point equidistant to two clusters goes to the cluster
of the smaller core index, and centres are sums in input order, so a permutation can change those
only in ties and in the last bits. The clusters are sorted by decreasing support, then by the
canonical centre's :math:`(n_x, n_y, n_z, d)`, then by their smallest core index.
"""

from ._cluster import PlaneCluster, PlaneClustering, cluster_planes, default_scale
from ._groups import (
    DihedralCompletion,
    DihedralGroup,
    RotationAxes,
    complete_dihedral,
    rotation_axes,
)

__all__ = [
    "DihedralCompletion",
    "DihedralGroup",
    "PlaneCluster",
    "PlaneClustering",
    "RotationAxes",
    "cluster_planes",
    "complete_dihedral",
    "default_scale",
    "rotation_axes",
]
