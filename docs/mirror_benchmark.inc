The benchmark
-------------

``benchmarks/bench_mirror.py FOLDER --rst table.inc --figure figure.png`` (its docstring
describes the measures) on 58 public meshes: the models of trimesh's test suite, the common 3D
test models (Suzanne, the teapot, Spot, the fandisk, ...) and the first items of the ABC dataset
of CAD models; two are skipped as flat. Each shape is under a random similarity; the reference
planes come from an exhaustive search; a plane is true when its SDE is at most 1e-4. The last
run, on 2 cores shared with other jobs (load average 7.7 at the start and at the end):

.. list-table::
   :header-rows: 1

   * - measure
     - 58 public meshes
   * - shapes (with mirror planes)
     - 56 (50)
   * - reference planes all found
     - 54/56
   * - every returned plane SDE <= 1e-4
     - 54/56
   * - best plane worse than PCA's
     - 1/56
   * - crop 15 %: top plane true
     - 44/50
   * - crop 30 %: top plane true
     - 43/50
   * - crop 15 %, 30 %: no plane on a shape without
     - 6, 5 of 6
   * - same planes for every seed
     - 50/56
   * - time median / max (s)
     - 0.347 / 1.701
   * - CPU median / max (s)
     - 0.327 / 1.465

The two shapes whose reference planes are not all found are spheres (every plane through the
centre is a mirror plane). Every shape took at most 1.7 s (``tube.obj``); ``soup.stl``, a soup
of 100 triangles with no mirror plane, took 21 s before the SDE guard of the ICP (an SDE over
fewer than 90 % observable points vouches for nothing) and the one-step duplicate test of
:func:`symplane.complete_dihedral`, and takes 0.5 s. The shapes whose returned planes are not
all true are the Duck (an open mesh: its best plane's SDE is 1.5e-4, the best principal
plane's 1.2e-4, the best of the exhaustive search 7.9e-5 on 2,000 samples and 1.2e-4 on the
benchmark's 1,000) and ``cycloidal.ply`` (a gear of more than 12 teeth, reported as a surface
of revolution: its best plane has an SDE of 1.1e-5, the best principal plane 7.9e-5, the plane
at right angles to the best 1.2e-4).

.. figure:: /_static/mirror/benchmark.png
   :alt: Left: the SDE of the best returned plane against that of the best principal plane,
         per shape. Right: the cumulative distribution of the time per shape.

   Left: the SDE of the best plane returned against the best principal plane's (PCA), one
   point per shape; the dashed lines mark the 1e-4 of a true plane. Right: the fraction of
   shapes found within a time, with the 0.2 s goal dashed.
