"""Training data for a symmetry detector as a folder anyone can read: images, ``.npz``, JSON.

A *dataset folder* holds one :class:`~symplane.augment.DetectionSample` per image: the image,
its camera-frame point map, the valid mask, the symmetry planes in that camera, their
visibility (the paper's Alg. 1) and the intrinsics. ``symplane export-dataset`` writes one
from an annotated photo collection (:func:`symplane.annotate.training_samples`) or from a saved
synthetic scene; :func:`view_entries` and :func:`write_dataset` do it from Python, for
rendered scenes among others; :func:`read_dataset` reads it, and
:class:`symplane.torch.PlaneDataset` serves it to a training loop.

Layout (format ``"symplane-detection-dataset"``, version 1)
------------------------------------------------------------

::

    DATASET/
        index.json                 format, version, splits, scenes, one record per sample
        images/000000.png          the image: 8-bit RGB PNG (H, W, 3)
        geometry/000000.npz        its geometry (below)
        ...

Each ``geometry/*.npz`` is a standard numpy archive (``numpy.load`` reads it, no pickles):

==========  ===============  ==============================================================
array       dtype, shape     meaning
==========  ===============  ==============================================================
points      float64 or       the camera-frame 3D point of each pixel (OpenCV: x right, y
            float32,         down, z forward), in the scene's units; meaningful where
            (H, W, 3)        ``valid`` (elsewhere 0)
valid       bool, (H, W)     pixels with a point (from the depth map: depth > 0)
K           float64, (3, 3)  intrinsics, integer pixel centres: pixel ``(u, v)`` holds the
                             point ``x`` with ``(u, v, 1) ~ K x``
planes      float64, (P, 4)  the scene's symmetry planes in this camera, rows
                             ``[nx, ny, nz, d]`` with ``n . x + d = 0`` and ``|n| = 1``, in
                             the annotation's order and sign
visible     bool, (P,)       whether the image sees each plane (Alg. 1)
==========  ===============  ==============================================================

``index.json`` holds ``format``, ``version``, ``conventions`` (the same sentences as this
table), ``splits`` (``{"train": [scene, ...], "val": [...], "test": [...]}``: the split is by
scene, as the paper's 74 training and 19 test scenes), ``scenes`` (``name``, ``split``,
``n_samples``), ``samples`` (per sample: ``scene``, ``name``, the ``image`` and ``geometry``
file names relative to the folder, ``height``, ``width``, ``n_planes``, ``n_visible`` and
free-form ``tags``) and ``metadata`` (how it was made). A later version only adds fields and
arrays; a reader that knows version 1 reads it by ignoring them, and :func:`read_dataset`
refuses a version above the one it knows, naming the file.

Reading it without symplane takes the standard library and numpy (and any PNG reader):

>>> import json, tempfile, numpy as np
>>> from symplane import Plane
>>> from symplane.augment import DetectionSample
>>> s = DetectionSample(np.zeros((2, 3, 3), np.uint8), np.ones((2, 3, 3)), np.ones((2, 3), bool),
...                     Plane([[1.0, 0, 0]], [-0.5]), np.array([True]), np.eye(3))
>>> folder = tempfile.mkdtemp() + "/DATASET"
>>> _ = write_dataset(folder, [DatasetEntry("hall-0", "view_0", s)])
>>> index = json.load(open(f"{folder}/index.json"))
>>> rec = index["samples"][0]
>>> geo = np.load(f"{folder}/{rec['geometry']}")
>>> points, valid, planes = geo["points"], geo["valid"], geo["planes"]
>>> sdf = points[valid] @ planes[:, :3].T + planes[:, 3]   # signed distance to each plane
>>> index["splits"]["train"], sdf.shape, float(sdf[0, 0])
(['hall-0'], (6, 1), 0.5)
"""

from ._format import (
    FORMAT,
    FORMAT_VERSION,
    INDEX_SCHEMA,
    PAPER_TEST_FRACTION,
    SPLITS,
    DatasetEntry,
    DatasetIndex,
    SampleRecord,
    read_dataset,
    split_scenes,
    view_entries,
    write_dataset,
)

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "INDEX_SCHEMA",
    "PAPER_TEST_FRACTION",
    "SPLITS",
    "DatasetEntry",
    "DatasetIndex",
    "SampleRecord",
    "read_dataset",
    "split_scenes",
    "view_entries",
    "write_dataset",
]
