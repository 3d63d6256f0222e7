"""The detection-dataset folder: writing it atomically, reading it with every check."""

from __future__ import annotations

import json
import math
import os
import secrets
import shutil
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from .._internal.backend import to_host
from .._internal.checks import check_bool, check_instance, check_int, check_real
from .._internal.io import (
    check_path,
    new_staging_folder,
    read_png,
    within,
    write_png,
    write_text_atomic,
)
from .._internal.jsondoc import ANY, Arr, At, Int, Map, Obj, Str, is_plain_name, load_json
from ..augment import DetectionSample
from ..camera._pinhole import check_k
from ..errors import (
    ArgumentTypeError,
    FileFormatError,
    InvalidArgumentError,
    ShapeError,
    SymplaneError,
)
from ..plane import Plane
from ..synthetic import View
from ._npz import read_npz, write_npz

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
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

#: The ``format`` field of ``index.json``.
FORMAT = "symplane-detection-dataset"
#: The layout version :func:`write_dataset` writes and :func:`read_dataset` reads.
FORMAT_VERSION = 1
#: The splits a scene can belong to.
SPLITS = ("train", "val", "test")
#: The paper's share of test scenes: 19 of its 93 scenes.
PAPER_TEST_FRACTION = 19 / 93

# The arrays of a geometry file: shape (H, W, P stand for the record's numbers) and dtype kinds.
_GEOMETRY = ("points", "valid", "K", "planes", "visible")
# How far from 1 a stored normal may be (float32 storage of a float64 unit vector is 6e-8 off).
_UNIT_TOL = 1e-5


# --------------------------------------------------------------------------- records
@dataclass(frozen=True, eq=False)
class DatasetEntry:
    """One sample to write: the frame's :class:`~symplane.augment.DetectionSample` and its names.

    Parameters
    ----------
    scene : str
        The scene it belongs to: a plain file name (``"berlin"``, ``"facade-3"``). The split
        is by scene.
    name : str
        The frame's name, unique within the scene (``"01.jpg"``, ``"view_0002"``).
    sample : DetectionSample
        Image (uint8 RGB), camera-frame points, valid mask, planes, ``visible`` and ``K`` (all
        six required).
    tags : dict, optional
        Free-form JSON values stored with the sample (``{"kind": "tower"}``).

    Shapes
    ------
    - as :class:`~symplane.augment.DetectionSample`

    Examples
    --------
    >>> s = DetectionSample(np.zeros((2, 3, 3), np.uint8), np.ones((2, 3, 3)),
    ...                     np.ones((2, 3), bool), Plane([[1.0, 0, 0]], [0.5]),
    ...                     np.array([True]), np.eye(3))
    >>> DatasetEntry("hall-0", "view_0000", s, {"kind": "hall"}).scene
    'hall-0'
    """

    scene: str
    name: str
    sample: DetectionSample[Any]
    tags: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class SampleRecord:
    """One sample of a dataset's ``index.json``.

    Attributes
    ----------
    index : int
        Its position in the index.
    scene, name : str
        Its scene and frame.
    split : str
        Its scene's split: ``"train"``, ``"val"`` or ``"test"``.
    image, geometry : str
        Its files, relative to the dataset folder.
    height, width : int
        The image size.
    n_planes, n_visible : int
        How many planes it holds, and how many of them are visible.
    tags : dict
        Its free-form tags.

    Shapes
    ------
    - not applicable

    Examples
    --------
    >>> SampleRecord(0, "a", "v", "train", "images/000000.png", "geometry/000000.npz", 4, 6,
    ...              1, 1, {}).split
    'train'
    """

    index: int
    scene: str
    name: str
    split: str
    image: str
    geometry: str
    height: int
    width: int
    n_planes: int
    n_visible: int
    tags: dict[str, Any]


# --------------------------------------------------------------------------- splits
def split_scenes(
    scenes: Iterable[str],
    *,
    test_fraction: float = PAPER_TEST_FRACTION,
    val_fraction: float = 0.0,
    seed: int = 0,
) -> dict[str, str]:
    """Assign each scene to ``"train"``, ``"val"`` or ``"test"``, as the paper splits by scene.

    The distinct scene names are sorted and permuted by ``seed``; the first
    ``round(n * test_fraction)`` become test scenes, the next ``round(n * val_fraction)``
    validation scenes, the rest training scenes (rounded half up). The paper's split is 74
    training and 19 test scenes of 93 (:data:`PAPER_TEST_FRACTION`). The result depends only on
    the set of names and ``seed``.

    Parameters
    ----------
    scenes : iterable of str
        The scene names (repeats count once).
    test_fraction, val_fraction : float
        Shares of test and validation scenes, each in ``[0, 1]``, together at most 1.
    seed : int
        Seed of the permutation, ``>= 0``.

    Returns
    -------
    dict of str to str
        ``scene -> split``, in sorted scene order.

    Raises
    ------
    InvalidArgumentError
        If a fraction is outside ``[0, 1]`` or they add up to more than 1, ``seed`` is not an
        int ``>= 0``, or ``scenes`` is a string or holds something other than strings.

    Shapes
    ------
    - not applicable

    Examples
    --------
    >>> names = [f"s{i:02d}" for i in range(93)]
    >>> splits = split_scenes(names)
    >>> sum(v == "test" for v in splits.values()), sum(v == "train" for v in splits.values())
    (19, 74)
    >>> split_scenes(["berlin"])
    {'berlin': 'train'}
    """
    func = "split_scenes"
    if isinstance(scenes, (str, bytes)) or not isinstance(scenes, Iterable):
        raise ArgumentTypeError(
            f"{func}: `scenes` must be an iterable of str; got {type(scenes).__name__}"
        )
    names = sorted(set(_scene_names(scenes, func)))
    tf = check_real(test_fraction, func, "test_fraction", low=0.0, high=1.0)
    vf = check_real(val_fraction, func, "val_fraction", low=0.0, high=1.0)
    if tf + vf > 1.0:
        raise InvalidArgumentError(
            f"{func}: `test_fraction` + `val_fraction` must be <= 1; got {tf} + {vf}"
        )
    check_int(seed, func, "seed", low=0)
    n = len(names)
    n_test = math.floor(n * tf + 0.5)
    n_val = min(n - n_test, math.floor(n * vf + 0.5))
    order = np.random.default_rng(int(seed)).permutation(n)
    out = {}
    for rank, i in enumerate(order.tolist()):
        out[names[i]] = "test" if rank < n_test else "val" if rank < n_test + n_val else "train"
    return dict(sorted(out.items()))


def _scene_names(scenes: Iterable[Any], func: str) -> list[str]:
    out = []
    for s in scenes:
        if not isinstance(s, str):
            raise ArgumentTypeError(f"{func}: `scenes` must hold str; got {type(s).__name__}")
        out.append(s)
    return out


# --------------------------------------------------------------------------- writing
def view_entries(
    views: Sequence[View], scene: str, *, tags: Mapping[str, Any] | None = None
) -> list[DatasetEntry]:
    """Rendered synthetic views as dataset entries: exact depth, planes and visibility.

    Each :class:`~symplane.synthetic.View` becomes a sample with its image, its camera-frame
    points (:meth:`~symplane.synthetic.View.points_cam`, float64), ``valid``, ``planes_cam``,
    ``visible`` and ``K``, named after the view.

    Parameters
    ----------
    views : sequence of View
        The rendered views of one scene.
    scene : str
        The scene's name in the dataset (a plain file name).
    tags : dict, optional
        Tags stored with every sample (JSON values).

    Returns
    -------
    list of DatasetEntry
        One per view, in order.

    Raises
    ------
    ArgumentTypeError
        If ``views`` is not a sequence of View, ``scene`` not a str or ``tags`` not a dict.
    InvalidArgumentError
        If ``scene`` is not a plain file name.

    Shapes
    ------
    - per entry: as :class:`~symplane.augment.DetectionSample`

    Examples
    --------
    >>> pytest = __import__("pytest"); _ = pytest.importorskip("trimesh")
    >>> from symplane.synthetic import make_scene, render_views
    >>> views = render_views(make_scene("hall", seed=0), 2, size=28, seed=0)
    >>> [e.name for e in view_entries(views, "hall-0", tags={"kind": "hall"})]
    ['view_0000', 'view_0001']
    """
    func = "view_entries"
    if isinstance(views, (str, bytes)) or not isinstance(views, Sequence):
        raise ArgumentTypeError(
            f"{func}: `views` must be a sequence of View; got {type(views).__name__}"
        )
    name = _check_scene_name(scene, func, "scene")
    extra = _check_tags(tags, func)
    out = []
    for i, v in enumerate(views):
        check_instance(v, View, func, name=f"views[{i}]")
        sample: DetectionSample[Any] = DetectionSample(
            v.rgb, v.points_cam(), v.valid, v.planes_cam, v.visible, v.K
        )
        out.append(DatasetEntry(name, v.name, sample, dict(extra)))
    return out


def _check_scene_name(value: Any, func: str, name: str) -> str:
    if not isinstance(value, str):
        raise ArgumentTypeError(f"{func}: `{name}` must be a str; got {type(value).__name__}")
    if not is_plain_name(value) or value.startswith("."):
        raise InvalidArgumentError(
            f"{func}: `{name}` must be a plain file name (no '/', not hidden); got {value!r}"
        )
    return value


def _check_tags(tags: Any, func: str, name: str = "tags") -> dict[str, Any]:
    if tags is None:
        return {}
    if not isinstance(tags, Mapping):
        raise ArgumentTypeError(f"{func}: `{name}` must be a dict; got {type(tags).__name__}")
    out = dict(tags)
    for key in out:
        if not isinstance(key, str):
            raise ArgumentTypeError(f"{func}: `{name}` must have str keys; got {key!r}")
    try:
        json.dumps(out, allow_nan=False)
    except (TypeError, ValueError) as err:
        raise InvalidArgumentError(f"{func}: `{name}` must hold JSON values ({err})") from None
    return out


def _geometry_arrays(sample: DetectionSample[Any], where: str) -> dict[str, npt.NDArray[Any]]:
    """The arrays of a geometry file, from a checked sample (numpy, host, exact)."""
    image = to_host(sample.image)
    if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        raise ArgumentTypeError(
            f"{where}: `sample.image` must be uint8 RGB (H, W, 3); got {image.dtype} "
            f"{tuple(image.shape)}"
        )
    if sample.visible is None or sample.K is None:
        missing = "visible" if sample.visible is None else "K"
        raise InvalidArgumentError(f"{where}: `sample.{missing}` is required; got None")
    points = to_host(sample.points, widen_half=True)
    if points.dtype not in (np.float32, np.float64):
        points = points.astype(np.float64)
    if not np.isfinite(points).all():
        raise InvalidArgumentError(f"{where}: `sample.points` must be finite everywhere")
    planes = sample.planes.as_numpy()
    eq = np.concatenate(
        [
            np.asarray(planes.normal, np.float64).reshape(-1, 3),
            np.asarray(planes.offset, np.float64).reshape(-1, 1),
        ],
        axis=1,
    )
    return {
        "points": points,
        "valid": np.asarray(to_host(sample.valid), dtype=bool),
        "K": np.asarray(sample.K, dtype=np.float64),
        "planes": eq,
        "visible": np.asarray(sample.visible, dtype=bool),
    }


def _staging(folder: Path) -> Path:
    """A new hidden folder beside ``folder`` (same file system: moving it in is a rename).

    Named like :mod:`symplane.annotate`'s staging folders, ``.symplane-<label>-<8 hex>.tmp``,
    so that a run killed outright leaves nothing their clean-up does not recognise.
    """
    parent = folder.parent
    parent.mkdir(parents=True, exist_ok=True)
    return new_staging_folder(parent, folder.name)


def _commit(staging: Path, folder: Path) -> None:
    """Put ``staging`` at ``folder``: a rename; an existing dataset is replaced only then."""
    old = None
    if folder.exists() and any(folder.iterdir()):
        old = folder.parent / f".symplane-{folder.name}-old-{secrets.token_hex(4)}.tmp"
        os.replace(folder, old)
    elif folder.exists():
        folder.rmdir()
    os.replace(staging, folder)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def write_dataset(
    folder: str | Path,
    entries: Iterable[DatasetEntry],
    *,
    splits: Mapping[str, str] | str | None = None,
    metadata: Mapping[str, Any] | None = None,
    overwrite: bool = False,
) -> DatasetIndex:
    """Write samples as a dataset folder, atomically (layout: :mod:`symplane.dataset`).

    Everything is written into a hidden folder beside ``folder``, ``index.json`` last, and
    renamed into place once the last sample is written: a run that fails or is interrupted
    leaves ``folder`` as it was (no half-written index, no stray samples). The same entries
    give the same bytes on every run.

    Parameters
    ----------
    folder : str or Path
        The dataset folder to create (or an empty folder).
    entries : iterable of DatasetEntry
        The samples, in order (read once, one at a time).
    splits : dict or str, optional
        The split of each scene (``scene -> "train" | "val" | "test"``; every scene must be
        in it), one split for all scenes, or None for :func:`split_scenes`'s default (the
        paper's share of test scenes).
    metadata : dict, optional
        Free-form JSON values stored as ``index.json``'s ``metadata`` (the source, the
        command).
    overwrite : bool
        Replace a folder that is not empty (only once the new dataset is complete).

    Returns
    -------
    DatasetIndex
        The written dataset, read back (:func:`read_dataset`).

    Raises
    ------
    FileExistsError
        If ``folder`` exists, is not empty and ``overwrite`` is False (checked first).
    InvalidArgumentError
        If an entry repeats a (scene, name), a scene has no split, a split is unknown, the
        entries are empty, or a sample lacks ``visible`` or ``K`` or has non-finite points.
    ArgumentTypeError
        If an entry is not a :class:`DatasetEntry`, its image not uint8 RGB, or an option of
        the wrong type.

    Shapes
    ------
    - per sample as :class:`~symplane.augment.DetectionSample`

    Examples
    --------
    >>> import tempfile
    >>> s = DetectionSample(np.zeros((2, 3, 3), np.uint8), np.ones((2, 3, 3)),
    ...                     np.ones((2, 3), bool), Plane([[1.0, 0, 0]], [0.5]),
    ...                     np.array([True]), np.eye(3))
    >>> index = write_dataset(tempfile.mkdtemp() + "/d", [DatasetEntry("a", "v0", s)])
    >>> len(index), index.samples[0].split, sorted(p.name for p in index.root.iterdir())
    (1, 'train', ['geometry', 'images', 'index.json'])
    """
    func = "write_dataset"
    root = check_path(folder, func, "folder")
    overwrite = check_bool(overwrite, func, "overwrite")
    meta = _check_tags(metadata, func, "metadata")
    fixed: dict[str, str] | None = None
    one: str | None = None
    if isinstance(splits, str):
        one = _check_split(splits, func, "splits")
    elif isinstance(splits, Mapping):
        fixed = {}
        for k, v in splits.items():
            fixed[_check_scene_name(k, func, "splits")] = _check_split(v, func, f"splits[{k!r}]")
    elif splits is not None:
        raise ArgumentTypeError(
            f"{func}: `splits` must be a dict, a split name or None; got {type(splits).__name__}"
        )
    if isinstance(entries, (str, bytes, DatasetEntry)) or not isinstance(entries, Iterable):
        raise ArgumentTypeError(
            f"{func}: `entries` must be an iterable of DatasetEntry; got {type(entries).__name__}"
        )
    if root.exists() and not root.is_dir():
        raise FileExistsError(f"{func}: {str(root)!r} exists and is not a folder")
    if root.is_dir() and any(root.iterdir()) and not overwrite:
        raise FileExistsError(f"{func}: {str(root)!r} is not empty; pass overwrite=True")
    staging = _staging(root)
    try:
        samples = _write_samples(staging, entries, func)
        scenes = list(dict.fromkeys(s["scene"] for s in samples))
        counts = {s: sum(r["scene"] == s for r in samples) for s in scenes}
        if one is not None:
            assigned = dict.fromkeys(scenes, one)
        elif fixed is not None:
            lacking = [s for s in scenes if s not in fixed]
            if lacking:
                raise InvalidArgumentError(
                    f"{func}: `splits` has no split for the scene {lacking[0]!r}"
                )
            assigned = {s: fixed[s] for s in scenes}
        else:
            assigned = split_scenes(scenes)
        doc = {
            "format": FORMAT,
            "version": FORMAT_VERSION,
            "conventions": {
                "frame": "OpenCV camera frame of the image (x right, y down, z forward)",
                "planes": "rows [nx, ny, nz, d] with n.x + d = 0 and |n| = 1",
                "pixels": "integer pixel centres; K maps camera points to them",
                "points": "camera-frame point of each pixel; meaningful where valid",
            },
            "splits": {sp: [s for s in scenes if assigned[s] == sp] for sp in SPLITS},
            "scenes": [{"name": s, "split": assigned[s], "n_samples": counts[s]} for s in scenes],
            "samples": samples,
            "metadata": meta,
        }
        write_text_atomic(staging / "index.json", json.dumps(doc, indent=1, allow_nan=False))
        read_dataset(staging)  # what is committed reads back
        _commit(staging, root)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return read_dataset(root)


def _check_split(value: Any, func: str, name: str) -> str:
    if not isinstance(value, str) or value not in SPLITS:
        raise InvalidArgumentError(
            f"{func}: `{name}` must be one of {', '.join(map(repr, SPLITS))}; got {value!r}"
        )
    return value


def _write_samples(staging: Path, entries: Iterable[Any], func: str) -> list[dict[str, Any]]:
    (staging / "images").mkdir()
    (staging / "geometry").mkdir()
    seen: set[tuple[str, str]] = set()
    samples: list[dict[str, Any]] = []
    for i, e in enumerate(entries):
        where = f"{func}: `entries[{i}]`"
        if not isinstance(e, DatasetEntry):
            raise ArgumentTypeError(f"{where} must be a DatasetEntry; got {type(e).__name__}")
        scene = _check_scene_name(e.scene, where, "scene")
        if not isinstance(e.name, str) or not e.name:
            raise InvalidArgumentError(f"{where}: `name` must be a non-empty str; got {e.name!r}")
        if (scene, e.name) in seen:
            raise InvalidArgumentError(f"{where} repeats the sample {scene!r}/{e.name!r}")
        seen.add((scene, e.name))
        check_instance(e.sample, DetectionSample, where, name="sample")
        tags = _check_tags(e.tags, where)
        arrays = _geometry_arrays(e.sample, where)
        h, w = arrays["valid"].shape
        image, geometry = f"images/{i:06d}.png", f"geometry/{i:06d}.npz"
        write_png(staging / image, to_host(e.sample.image))
        write_npz(staging / geometry, arrays)
        samples.append(
            {
                "scene": scene,
                "name": e.name,
                "image": image,
                "geometry": geometry,
                "height": int(h),
                "width": int(w),
                "n_planes": int(arrays["planes"].shape[0]),
                "n_visible": int(arrays["visible"].sum()),
                "tags": tags,
            }
        )
    if not samples:
        raise InvalidArgumentError(f"{func}: `entries` is empty; a dataset needs a sample")
    return samples


# --------------------------------------------------------------------------- reading
def _check_dataset_index(doc: dict[str, Any], at: At) -> None:
    """Cross-field checks: splits partition the scenes, samples name known scenes, counts."""
    split_of: dict[str, str] = {}
    for sp, names in doc["splits"].items():
        if sp not in SPLITS:
            at.fail(f"field `splits` has the unknown split {sp!r}; expected {', '.join(SPLITS)}")
        for s in names:
            if s in split_of:
                at.fail(f"field `splits` puts the scene {s!r} in {split_of[s]!r} and {sp!r}")
            split_of[s] = sp
    counts: dict[str, int] = {}
    seen: set[tuple[str, str]] = set()
    for i, rec in enumerate(doc["samples"]):
        where = at.key("samples").index(i)
        if rec["scene"] not in split_of:
            where.fail(f"field `{where.field}.scene` {rec['scene']!r} is in no split")
        if (rec["scene"], rec["name"]) in seen:
            where.fail(f"repeats the sample {rec['scene']!r}/{rec['name']!r}")
        seen.add((rec["scene"], rec["name"]))
        if rec["n_visible"] > rec["n_planes"]:
            where.fail(
                f"field `{where.field}.n_visible` is {rec['n_visible']}, more than its "
                f"{rec['n_planes']} planes"
            )
        counts[rec["scene"]] = counts.get(rec["scene"], 0) + 1
    for j, s in enumerate(doc["scenes"]):
        where = at.key("scenes").index(j)
        if split_of.get(s["name"]) != s["split"]:
            where.fail(
                f"field `{where.field}.split` is {s['split']!r}; `splits` says "
                f"{split_of.get(s['name'])!r}"
            )
        if counts.get(s["name"], 0) != s["n_samples"]:
            where.fail(
                f"field `{where.field}.n_samples` is {s['n_samples']}; the index holds "
                f"{counts.get(s['name'], 0)} samples of {s['name']!r}"
            )


_SAMPLE = Obj(
    {
        "scene": Str(name="plain"),
        "name": Str(),
        "image": Str(name="relative"),
        "geometry": Str(name="relative"),
        "height": Int(low=1),
        "width": Int(low=1),
        "n_planes": Int(low=0),
        "n_visible": Int(low=0),
    },
    {"tags": Map(ANY)},
)
#: The schema of ``index.json``, as :func:`read_dataset` checks it.
INDEX_SCHEMA = Obj(
    {
        "splits": Map(Arr(Str(name="plain"))),
        "scenes": Arr(Obj({"name": Str(name="plain"), "split": Str(SPLITS), "n_samples": Int(0)})),
        "samples": Arr(_SAMPLE, min_length=1),
    },
    {"metadata": Map(ANY)},
    header=(FORMAT, FORMAT_VERSION),
    check=_check_dataset_index,
)


@dataclass(frozen=True, eq=False)
class DatasetIndex:
    """A dataset folder's checked ``index.json``: its samples, scenes and splits.

    Built by :func:`read_dataset`; :meth:`load` reads one sample. Loading is lazy: reading
    the index checks every field and that every file exists, and each sample's files are
    checked as they are read.

    Attributes
    ----------
    root : Path
        The dataset folder.
    samples : list of SampleRecord
        Every sample, in index order.
    splits : dict of str to list of str
        ``split -> scenes``.
    metadata : dict
        The index's free-form ``metadata``.

    Shapes
    ------
    - ``len(index)``: the number of samples

    Examples
    --------
    >>> import tempfile
    >>> s = DetectionSample(np.zeros((2, 3, 3), np.uint8), np.ones((2, 3, 3)),
    ...                     np.ones((2, 3), bool), Plane([[1.0, 0, 0]], [0.5]),
    ...                     np.array([True]), np.eye(3))
    >>> entries = [DatasetEntry("a", "v0", s), DatasetEntry("b", "v0", s)]
    >>> index = write_dataset(tempfile.mkdtemp() + "/d", entries, splits={"a": "train",
    ...                                                                   "b": "test"})
    >>> index.select("test"), index.scenes("train"), index.load(1).planes.shape
    ([1], ['a'], (1,))
    """

    root: Path
    samples: list[SampleRecord]
    splits: dict[str, list[str]]
    metadata: dict[str, Any]

    def __len__(self) -> int:
        return len(self.samples)

    def scenes(self, split: str | None = None) -> list[str]:
        """The scenes of ``split`` (all scenes for None), in index order.

        Parameters
        ----------
        split : str, optional
            ``"train"``, ``"val"`` or ``"test"``.

        Returns
        -------
        list of str
            Scene names.

        Raises
        ------
        InvalidArgumentError
            If ``split`` is not a known split.
        """
        if split is None:
            return list(dict.fromkeys(r.scene for r in self.samples))
        return list(self.splits.get(_check_split(split, "DatasetIndex.scenes", "split"), []))

    def select(self, split: str | Sequence[str] | None = None) -> list[int]:
        """The indices of the samples in ``split`` (one split or several; None: all).

        Parameters
        ----------
        split : str or sequence of str, optional
            The split(s) to keep.

        Returns
        -------
        list of int
            Sample indices, in index order.

        Raises
        ------
        InvalidArgumentError
            If a split is not a known split.
        """
        func = "DatasetIndex.select"
        if split is None:
            return list(range(len(self.samples)))
        if isinstance(split, str):
            names = [split]
        elif isinstance(split, (list, tuple)):
            names = list(split)
        else:
            raise InvalidArgumentError(
                f"{func}: `split` must be a split name, a list of them or None; got {split!r}"
            )
        wanted = {_check_split(s, func, "split") for s in names}
        return [r.index for r in self.samples if r.split in wanted]

    def load(self, index: int) -> DetectionSample[npt.NDArray[Any]]:
        """Read sample ``index``: its image and geometry, checked against its record.

        Parameters
        ----------
        index : int
            The sample, ``0 <= index < len(self)`` (negative counts from the end).

        Returns
        -------
        DetectionSample
            numpy arrays: image uint8 ``(H, W, 3)``, points as stored (float32 or float64),
            valid, planes, visible, ``K``.

        Raises
        ------
        FileFormatError
            If a file is missing, damaged, or disagrees with ``index.json`` (its size, its
            number of planes), or holds non-finite points, non-unit normals or an invalid
            ``K``; the message names the file.
        InvalidArgumentError
            If ``index`` is not an int in range.
        """
        n = len(self.samples)
        i = check_int(index, "DatasetIndex.load", "index", low=-n, high=n - 1)
        return _load(self.root, self.samples[i])


def read_dataset(folder: str | Path) -> DatasetIndex:
    """Read and check a dataset folder's ``index.json`` (layout: :mod:`symplane.dataset`).

    Parameters
    ----------
    folder : str or Path
        The dataset folder.

    Returns
    -------
    DatasetIndex
        Its samples, scenes and splits.

    Raises
    ------
    FileFormatError
        If ``index.json`` is missing or is not a dataset index of a version this symplane
        reads, a field is wrong (the message names the file and the field), or a sample's file
        is missing or lies outside the folder (the message names it).
    InvalidArgumentError
        If ``folder`` is not a path.

    Shapes
    ------
    - not applicable

    Examples
    --------
    >>> import tempfile
    >>> read_dataset(tempfile.mkdtemp())
    Traceback (most recent call last):
    ...
    symplane.errors.FileFormatError: read_dataset: '.../index.json' does not exist ...
    """
    func = "read_dataset"
    root = check_path(folder, func, "folder", file=False, empty=True)
    path = root / "index.json"
    if not path.is_file():
        raise FileFormatError(
            f"{func}: {str(path)!r} does not exist or is not a file: `folder` {str(root)!r} is "
            "not a dataset folder"
        )
    doc = load_json(path, func, INDEX_SCHEMA, missing=FileFormatError)
    within(root, path, func)
    split_of = {s: sp for sp, names in doc["splits"].items() for s in names}
    records = []
    for i, rec in enumerate(doc["samples"]):
        for key in ("image", "geometry"):
            file = root / rec[key]
            within(root, file, func)
            if not file.is_file():
                raise FileFormatError(
                    f"{func}: {str(path)!r}: sample {i} ({rec['scene']!r}/{rec['name']!r}): "
                    f"its {key} file {str(file)!r} is missing"
                )
        records.append(
            SampleRecord(
                index=i,
                scene=rec["scene"],
                name=rec["name"],
                split=split_of[rec["scene"]],
                image=rec["image"],
                geometry=rec["geometry"],
                height=rec["height"],
                width=rec["width"],
                n_planes=rec["n_planes"],
                n_visible=rec["n_visible"],
                tags=dict(rec.get("tags", {})),
            )
        )
    splits = {sp: list(doc["splits"].get(sp, [])) for sp in SPLITS}
    return DatasetIndex(root, records, splits, dict(doc.get("metadata", {})))


def _load(root: Path, rec: SampleRecord) -> DetectionSample[npt.NDArray[Any]]:
    func = "DatasetIndex.load"
    h, w, p = rec.height, rec.width, rec.n_planes
    image_path, geometry_path = root / rec.image, root / rec.geometry
    for file in (image_path, geometry_path):
        within(root, file, func)
        if not file.is_file():
            raise FileFormatError(f"{func}: {str(file)!r} is missing (sample {rec.index})")
    try:
        image = read_png(image_path, size=(h, w))
    except FileNotFoundError:
        raise FileFormatError(f"{func}: {str(image_path)!r} is missing") from None
    where = f"{func}: {str(geometry_path)!r}"
    if image.ndim != 3:
        raise FileFormatError(f"{func}: {str(image_path)!r} is not an RGB image")
    specs: dict[str, tuple[tuple[int | None, ...], str]] = {
        "points": ((h, w, 3), "f"),
        "valid": ((h, w), "b"),
        "K": ((3, 3), "f"),
        "planes": ((None, 4), "f"),
        "visible": ((None,), "b"),
    }
    arrays = read_npz(geometry_path, func, specs)
    planes, visible = arrays["planes"], arrays["visible"]
    if planes.shape[0] != p or visible.shape[0] != p:
        raise FileFormatError(
            f"{where} holds {planes.shape[0]} planes and {visible.shape[0]} visibility flags; "
            f"index.json says the sample has {p} planes"
        )
    if int(visible.sum()) != rec.n_visible:
        raise FileFormatError(
            f"{where} has {int(visible.sum())} visible planes; index.json says {rec.n_visible}"
        )
    points = arrays["points"]
    if points.dtype not in (np.float32, np.float64) or planes.dtype != np.float64:
        raise FileFormatError(
            f"{where} stores points as {points.dtype} and planes as {planes.dtype}; expected "
            "float32 or float64 points and float64 planes"
        )
    for name in ("points", "planes", "K"):
        if not np.isfinite(arrays[name]).all():
            raise FileFormatError(f"{where}: {name!r} holds NaN or infinite values")
    norms = np.linalg.norm(planes[:, :3], axis=1)
    if norms.size and float(np.abs(norms - 1.0).max()) > _UNIT_TOL:
        raise FileFormatError(f"{where}: 'planes' has normals that are not of unit length")
    try:
        k = check_k(arrays["K"], func)
        plane = Plane.from_unit(planes[:, :3].copy(), planes[:, 3].copy(), validate=False)
        return DetectionSample(image, points, arrays["valid"], plane, visible, k)
    except (SymplaneError, ShapeError) as err:
        raise FileFormatError(f"{where}: {err}") from None
