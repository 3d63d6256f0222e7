"""The ``symplane`` command line.

``symplane annotate IMAGES_DIR [--reconstruction DIR] [--depth stereo|sparse|DIR] --out
planes.json [--viz DIR]``

``symplane annotate-batch ROOT --out OUTDIR [--depth stereo|sparse|DIR] [--viz] [--resume]
[--engine processes|dask]``

``symplane mirror MESH_OR_CLOUD --out planes.json [--viz picture.png] [--max-planes N]
[--min-score S] [--seed N] [--points N]``

``symplane --version``

``IMAGES_DIR`` is either a folder of photos (structure from motion runs with pycolmap on the CPU
unless ``--reconstruction`` points at an existing COLMAP model) or a saved synthetic scene
folder (it has a ``scene.json``; its depth maps and cameras are used, no SfM). The planes go to
``--out`` as versioned JSON (schema in :mod:`symplane.annotate.export`); ``--viz`` adds one PNG
per image with the planes drawn over it and ``scene.glb``/``scene.ply``.

``--depth`` chooses the dense depth the matches are lifted with (the paper's dense depth by
default): ``stereo`` (plane-sweep stereo from the SfM cameras,
:func:`symplane.annotate.stereo_depth`; a synthetic scene keeps its rendered depth),
``sparse`` (the SfM points alone) or a folder of depth maps made elsewhere (COLMAP's
``depth_maps/*.bin``, ``.npy``, 16-bit PNG in millimetres; aligned to the SfM points,
:mod:`symplane.annotate.depth_io`). For ``annotate-batch`` a folder is relative to each scene
folder. The maps used are written next to ``--out``, as ``depth/<image name>.npy``, and their
coverage is in the summary. A run that finds no plane says why on stderr (``symplane: no plane
found: ...``, the main rejection reason with its figures and the option that would help) and
in the JSON (``diagnosis``).

Every option is checked before anything slow starts: the numbers (``--max-size`` at least 16,
``--features``, ``--min-pairs`` and ``--workers`` at least 1, ``--neighbors`` and ``--seed`` at
least 0, ``--min-registered`` at least 2), that files can be created where ``--out``,
``--viz`` and ``--work-dir`` point (nothing is left behind by the check), and that the optional
dependencies the run needs are installed (all missing ones are named in one message).

For the same inputs and ``--seed`` the output is the same, byte for byte except its
``timings``, whatever ``--workers`` or ``--serial`` (structure from motion runs seeded and
single-threaded).

``annotate-batch`` annotates every scene folder under ``ROOT`` (a saved synthetic scene, or a
folder of photos with an optional COLMAP model in ``sparse/0`` or ``sparse/``) into
``OUTDIR/<scene>/planes.json`` (and ``OUTDIR/<scene>/viz/`` with ``--viz``) and writes
``OUTDIR/index.json`` (:mod:`symplane.annotate.batch`). One failing scene does not stop the
batch; the exit status is then 1 and the failed scenes are named on stderr. ``--resume`` keeps
the scenes whose outputs are complete. ``--engine dask`` runs the scenes on a Dask cluster
(``--dask-address``, or a local one started for the run).

Outputs are committed only when the whole run succeeds: they are written into hidden staging
folders next to their destinations, then moved into place, the ``--viz`` files first and
``planes.json`` last. A failed or interrupted run leaves the previous outputs and no temporary
files.

``mirror`` finds the mirror planes and rotation axes of a mesh (any format trimesh reads, sampled
with ``--points`` points by area) or of a point array (``.npy``, or text ``.txt``/``.xyz``/
``.csv`` with 3 columns, or 6 with normals) with :func:`symplane.find_mirror_planes`,
:func:`symplane.mirror_error` and :func:`symplane.find_rotation_axes`, and writes them as JSON
in its own format, ``symplane-mirror`` (schema in :mod:`symplane.cli._mirror`: planes, scores,
SDE, rotation axes, units); ``--viz`` also writes a PNG picture of the shape and its planes. A
file that is neither a point array nor a mesh format trimesh reads (a photo) is refused with one
line.

Exit status: 0 on success; 2 for bad input (a bad option or folder, an empty folder, an
unreadable image, a malformed input file such as a ``scene.json`` that is not a scene, a missing
dependency), with one ``symplane: error: ...`` line on stderr; 1 when
the reconstruction registers too few images or another step fails, or when a scene of a batch
failed (one ``symplane: failed: <scene>: <reason>`` line each); 130 (128 + SIGINT) after
Ctrl-C and 143 (128 + SIGTERM) after SIGTERM, which is handled like Ctrl-C: the process pool is
stopped, temporary folders are removed and ``symplane: interrupted`` is printed. Never a
traceback.
"""

from ._main import build_parser, main

__all__ = ["build_parser", "main"]
