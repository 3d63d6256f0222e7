The benchmark
-------------

``benchmarks/bench_mirror.py FOLDER --rst table.inc --figure figure.png`` (its docstring
describes the measures) on 57 public meshes: the models of trimesh's test suite, the common 3D
test models (Suzanne, the teapot, Spot, the fandisk, ...) and the first items of the ABC dataset
of CAD models; one is skipped as flat. Each shape is under a random similarity; the reference
planes come from an exhaustive search; a plane is true when its SDE is at most 1e-4. The last
run, on 2 cores shared with other jobs (load average 10.6 at the start, 3.9 at the end):

.. list-table::
   :header-rows: 1

   * - measure
     - 57 public meshes
   * - shapes (with mirror planes)
     - 56 (50)
   * - reference planes all found
     - 54/56
   * - every returned plane SDE <= 1e-4
     - 52/56
   * - best plane worse than PCA's
     - 3/56
   * - crop 15 %: top plane true
     - 43/50
   * - crop 30 %: top plane true
     - 42/50
   * - crop 15 %, 30 %: no plane on a shape without
     - 6, 6 of 6
   * - same planes for every seed
     - 49/56
   * - time median / max (s)
     - 0.410 / 21.079
   * - CPU median / max (s)
     - 0.277 / 15.957

The two shapes whose reference planes are not all found are spheres (every plane through the
centre is a mirror plane). The slowest shapes are ``soup.stl`` (100 faces, no mirror plane:
21 s) and ``cycloidal.ply`` (3.3 s); every other shape took at most 1.5 s.

.. figure:: /_static/mirror/benchmark.png
   :alt: Left: the SDE of the best returned plane against that of the best principal plane,
         per shape. Right: the cumulative distribution of the time per shape.

   Left: the SDE of the best plane returned against the best principal plane's (PCA), one
   point per shape; the dashed lines mark the 1e-4 of a true plane. Right: the fraction of
   shapes found within a time, with the 0.2 s goal dashed.
