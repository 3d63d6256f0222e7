.. Figures of benchmarks/bench_depth.py (issue 21), measured on a shared 2-core machine.

.. list-table:: Plane-sweep stereo at 1024 px (goals: error <= 1 %, coverage >= 50 %, <= 10 s per image)
   :header-rows: 1

   * - set
     - median relative error (held-out SfM points)
     - median coverage of the full pixel grid
     - s per image (CPU s)
     - load average
   * - Berlin, 3 photos
     - 0.15 %
     - 59 % (per image 39, 59, 60 %)
     - 7.1 (3.5)
     - 7.1
   * - generated facade, 12 views
     - 0.19 % (0.17 % against the exact depth of every pixel)
     - 42 % (73 % of the pixels that see the scene; a third of each view is sky)
     - 11.2 (4.9)
     - 10.5

- **Berlin**: ``01.jpg`` is the farthest photo; only the middle of it is seen by the two closer
  ones, which bounds its coverage (39 %).
- **Generated facade**: against the exact depth, 92 % of the depths are within 1 % and 2.0 %
  are more than 5 % off.
- **Rectified SGBM** (the baseline, same neighbours and agreement test): on Berlin no pair can
  be rectified (every epipole inside the image, or a 97 to 911 px disparity range on a 768 px
  line): 0 % coverage. On the generated scene, where 19 of its 24 pairs can be rectified, it
  covers 54 % at 2.3 s per image, but only 53 % of its depths are within 1 % of the exact
  depth and 30 % are more than 5 % off (its smoothness term fills the untextured and occluded
  regions with plausible, wrong depth). The plane sweep with its consistency checks is the
  method.
- **Lifted 3D pairs per image pair** (dense / SfM points alone, same matches): Berlin median
  143 against 49, 3.6 times as many (2.2 to 8.0 times over the 9 pairs), one plane from all 9
  pairs either way, the dense plane 0.29° from the sparse one, 0.02° from vertical (sparse
  0.18°) and a slightly better mirror of the SfM points (reflected points 1.455 against 1.461
  point spacings from the nearest point). Generated facade: median 190 against 39, 4.4 times
  (3.0 to 7.6 times over 132 pairs); the plane is 0.014° from the true plane (sparse 0.018°).
- **Consistency checks**: on the generated scene (window 15), dropping the left-right check
  (``min_views=1``) raised the coverage from 37 to 41 % but the share of depths more than 2 %
  off from 2.8 to 10.1 %; a third neighbour (``n_neighbors=3``) raised it to 41 % at twice the
  time. Windows of 21 pixels and an NCC of at least 0.6 (the defaults) raised the coverage of
  both sets (Berlin 56 to 59 %, the generated scene 37 to 42 %) at the same error.
