Full run: ``python examples/train_detector.py`` (3 seeds × 7 variants, 2 worker processes of
one thread each) took 5035 s (84 min) on this project's 2-core x86 CPU. Held-out scenes: 96
images of 16 scenes, mean ± standard deviation over seeds 0, 1, 2, with the Eq. 9 confidence
threshold 2. The paper's rows are its Table 1 and Table A2 (ArchSym test set, VGGT-1B backbone),
given for their ordering, not for their values.

.. list-table::
   :header-rows: 1

   * - Method
     - Geodesic (°) ↓
     - F@1° ↑
     - F@5° ↑
     - F@15° ↑
     - E_dense ↓
     - planes/image
   * - SymmetryHead (default: path FiLM, camera sign)
     - 15.35 ± 0.41
     - 0.004 ± 0.002
     - 0.088 ± 0.008
     - 0.447 ± 0.021
     - 0.1553 ± 0.0030
     - 6.90 ± 0.12
   * - SymmetryHead, sign-invariant loss
     - 15.09 ± 0.32
     - 0.002 ± 0.001
     - 0.085 ± 0.015
     - 0.426 ± 0.018
     - 0.1538 ± 0.0043
     - 7.18 ± 0.09
   * - SymmetryHead, annotation's sign
     - 17.12 ± 1.27
     - 0.004 ± 0.006
     - 0.062 ± 0.021
     - 0.339 ± 0.029
     - 0.1654 ± 0.0114
     - 6.56 ± 0.30
   * - Direct
     - 14.12 ± 0.37
     - 0.006 ± 0.004
     - 0.122 ± 0.022
     - 0.497 ± 0.021
     - 0.1774 ± 0.0018
     - 7.53 ± 0.16
   * - w/o FiLM
     - 15.13 ± 0.59
     - 0.007 ± 0.006
     - 0.104 ± 0.007
     - 0.478 ± 0.014
     - 0.1505 ± 0.0040
     - 6.88 ± 0.38
   * - w/ GT targets
     - 19.69 ± 1.97
     - 0.005 ± 0.003
     - 0.062 ± 0.015
     - 0.318 ± 0.025
     - 0.2071 ± 0.0085
     - 6.18 ± 0.53
   * - *paper:* *Direct*
     - 5.06
     - 0.16
     - 0.64
     - 0.81
     - 0.18
     - \
   * - *paper:* *ArchSym (full)*
     - 3.71
     - 0.25
     - 0.70
     - 0.84
     - 0.13
     - \
   * - *paper:* *w/o FiLM*
     - 6.72
     - 0.16
     - 0.51
     - 0.73
     - 0.20
     - \
   * - *paper:* *w/ GT targets*
     - 6.99
     - 0.13
     - 0.48
     - 0.73
     - 0.19
     - \

**What the table shows.**

- **The sign problem was real, and either cure fixes it.** With the annotation's sign, the same
  plane is seen from opposite sides in 48.6 % of view pairs (2.8 % of (view, plane) have the
  camera within 0.05 normalised units of the plane). Training on that sign costs 1.8° of
  geodesic error and 0.010 of E_dense, with three times the seed spread.
- **The camera rule and the sign-invariant loss cannot be told apart.** On held-out scenes, the
  invariant loss is 0.26° and 0.0015 better, inside the spread. On validation scenes it is 0.7°
  better in angle and 0.004 worse in E_dense (16.18 ± 0.89° and 0.1773, against 16.91 ± 0.16° and
  0.1732). The camera rule stays the default: it gives each plane one target map that any loss
  can use, and its matching cost is half as expensive.
- **Against Direct, the paper's ordering holds on E_dense and not on the angles.** SymmetryHead
  places its planes better: E_dense 0.155 against 0.177, seven times the spread. This is the
  paper's qualitative reading: Direct gets normals roughly right but places the planes off the
  geometry. Direct is ahead on the geodesic error (14.12° against 15.35°, three times the spread)
  and on F@5.
- **w/ GT targets is clearly worse (19.7°, E_dense 0.207), as in the paper.**
- **w/o FiLM is not worse at this scale** (15.13°, E_dense 0.1505). It is level with the full
  model, or slightly better, where the paper finds FiLM worth 3° and 0.07.

**The oracle experiment.** Would better point maps let the signed-distance head overtake Direct
on angles? Both heads were rerun with the ground-truth point map. The SDF head was trained on
targets computed on the ground-truth points and fitted on them; Direct was trained on GT-frame
planes. Both were evaluated in the ground-truth frame:

.. list-table::
   :header-rows: 1

   * - Method
     - Geodesic (°) ↓
     - F@1° ↑
     - F@5° ↑
     - F@15° ↑
     - E_dense ↓
     - planes/image
   * - SymmetryHead, GT targets, fit on GT points
     - 23.62 ± 1.35
     - 0.004 ± 0.001
     - 0.071 ± 0.015
     - 0.241 ± 0.022
     - 0.1921 ± 0.0130
     - 6.18 ± 0.53
   * - Direct, GT-frame planes
     - 14.11 ± 0.25
     - 0.006 ± 0.001
     - 0.123 ± 0.013
     - 0.511 ± 0.011
     - 0.1811 ± 0.0099
     - 7.60 ± 0.11

Perfect points do not help the signed-distance head: fitted on them, it is worse (23.6°) than
the same head fitted on the backbone's own points (19.7°, the "w/ GT targets" row above).
The head sees the image only through the backbone's tokens, so it predicts distances consistent
with the backbone's geometry. A plane fit on points that disagree with those distances degrades,
whether the points are better or not. That is the paper's argument for self-consistent targets,
here from the other side. What limits the angles at this scale is therefore the accuracy of the
predicted signed-distance maps themselves, not the point map. A tiny head decodes 56×56 maps
from 64 patch tokens, with a residual L1 error of 0.03 point-map units (see the curves), and
over-predicts: 6.9 planes per image against 3.4 visible. The paper's model decodes VGGT's 1024-
and 2048-wide tokens at 518². The Direct head regresses the normal directly, which is what the
geodesic error scores.

**The Eq. 9 threshold**, for the default head (the same trained models at every threshold):

validation scenes

.. list-table::
   :header-rows: 1

   * - conf_threshold
     - Geodesic (°)
     - F@5°
     - E_dense
     - planes/image
   * - 1
     - 16.94 ± 0.13
     - 0.091 ± 0.014
     - 0.1729 ± 0.0024
     - 6.49 ± 0.45
   * - 1.5
     - 16.91 ± 0.09
     - 0.090 ± 0.013
     - 0.1729 ± 0.0023
     - 6.49 ± 0.45
   * - 2
     - 16.91 ± 0.16
     - 0.088 ± 0.016
     - 0.1732 ± 0.0020
     - 6.49 ± 0.45
   * - 3
     - 17.04 ± 0.13
     - 0.084 ± 0.021
     - 0.1748 ± 0.0033
     - 6.49 ± 0.45
   * - 5
     - 16.62 ± 0.34
     - 0.076 ± 0.007
     - 0.1757 ± 0.0058
     - 6.49 ± 0.45

held-out scenes

.. list-table::
   :header-rows: 1

   * - conf_threshold
     - Geodesic (°)
     - F@5°
     - E_dense
     - planes/image
   * - 1
     - 15.42 ± 0.35
     - 0.087 ± 0.009
     - 0.1553 ± 0.0029
     - 6.90 ± 0.12
   * - 1.5
     - 15.40 ± 0.38
     - 0.087 ± 0.010
     - 0.1552 ± 0.0029
     - 6.90 ± 0.12
   * - 2
     - 15.35 ± 0.41
     - 0.088 ± 0.008
     - 0.1553 ± 0.0030
     - 6.90 ± 0.12
   * - 3
     - 15.12 ± 0.45
     - 0.091 ± 0.012
     - 0.1553 ± 0.0048
     - 6.90 ± 0.12
   * - 5
     - 15.17 ± 0.57
     - 0.102 ± 0.007
     - 0.1567 ± 0.0070
     - 6.90 ± 0.12

Between 1 and 3 the threshold changes little: about 0.1° and 0.002 of E_dense on validation,
within the seed spread. 5 trades F@5 for geodesic error. The default, 2, is within the noise of
the best value on every validation metric. It is the threshold whose meaning is stated: a
predicted error below α/2.
