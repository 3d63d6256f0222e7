"""Many scenes: every scene folder under a root annotated, one ``planes.json`` each, an index.

:func:`annotate_many` (``symplane annotate-batch ROOT --out OUTDIR``) finds the scene folders
under ``ROOT`` (:func:`find_scenes`), annotates each one in a worker (a process pool, or a Dask
cluster) and writes::

    OUTDIR/
        index.json                  one record per scene (below), rewritten after every scene
        <scene>/planes.json         as ``symplane annotate --out`` (schema in ``export``)
        <scene>/viz/                with ``viz=True``: overlays, scene.glb, scene.ply

``<scene>`` is the scene folder's path relative to ``ROOT``. Index schema
(``format = "symplane-batch-index"``, ``version = 1``)::

    {"format": "symplane-batch-index", "version": 1,
     "root": "/abs/ROOT" | null,             # null when the scene folders were listed
     "settings": {"seed": 0, "viz": false, ...},
     "counts": {"ok": 2, "failed": 1, "skipped": 0},
     "scenes": [{"name": "a", "status": "ok" | "failed" | "skipped",
                 "reason": null | "one line",  # why it failed / was skipped
                 "n_planes": 2 | null, "source": "synthetic" | "colmap" | "sfm" | null,
                 "resumed": false,             # true: complete output kept from an earlier run
                 "planes_json": "a/planes.json" | null,
                 "timings": {"load": s, "annotate": s, "write": s, "total": s}}, ...]}

Scenes are listed by name. ``ok``: the scene's outputs are complete (an ``ok`` scene without a
plane has the reason no plane was found, :attr:`SceneAnnotation.diagnosis
<symplane.annotate.SceneAnnotation.diagnosis>`, as its ``reason``); ``failed``: the
annotation raised (the reason is the error, on one line); ``skipped``: not annotated in this
run, because the batch was interrupted (or killed) before the scene finished.

Each scene also gets ``<scene>/depth/`` (its depth maps, as ``symplane annotate`` writes them).
A ``depth`` option that names a folder (not ``"stereo"`` or ``"sparse"``) is relative to each
scene folder, e.g. ``depth="dense/stereo/depth_maps"`` for COLMAP workspaces.

**Progress inside the scenes.** While a scene runs, its worker keeps a one-line record of the
stage it is in (``structure from motion``, ``depth``, ``features``, ``pairs``,
``clustering``) and how far it got in ``OUTDIR/.symplane-progress/<n>.json``; the progress
bar shows them for the running scenes. The folder is removed when the batch ends.

Every output is committed only when complete (staging folders, then renames, ``planes.json``
last, as ``symplane annotate`` does), and ``index.json`` is written atomically. A batch killed
outright (``kill -9``) can leave staging folders and temporary files behind; the next batch
into the same ``OUTDIR`` removes them (by their names, ``.symplane-*-<hex>.tmp`` and
``.<file>.<hex>.tmp``, which nothing else uses) before it starts. Two batches must not write
into the same ``OUTDIR`` at the same time.

Determinism: each scene is annotated with ``executor="serial"`` and the batch's ``seed``
(photos without a model go through deterministic structure from motion), so its
``planes.json`` is the same whatever the engine, the worker count or the order in which the
scenes finish; only the ``timings`` differ.
"""

from __future__ import annotations

import json
import os
import shutil
import threading
import time
from collections.abc import Callable, Generator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

from .._internal.checks import check_bool, check_int, check_items, check_mapping
from .._internal.io import check_path, within, write_text_atomic
from .._internal.jsondoc import Arr, At, Bool, Int, Map, Nullable, Num, Obj, Str, load_json
from ..errors import ArgumentTypeError, InvalidArgumentError, SymplaneError
from ._diagnosis import Diagnosis
from ._parallel import import_distributed, run_dask, run_processes
from ._settings import check_workers
from ._staging import remove_leftovers, write_outputs
from .colmap import load_scene_images
from .export import read_annotation_json
from .pipeline import annotate_scene
from .scene import IMAGE_SUFFIXES, AnnotationInputError, is_synthetic_folder

__all__ = [
    "INDEX_FORMAT",
    "INDEX_VERSION",
    "BatchRecord",
    "Engine",
    "SceneFolder",
    "annotate_many",
    "find_scenes",
    "read_index",
]

#: The ``format`` field of ``index.json``.
INDEX_FORMAT = "symplane-batch-index"
#: The index schema version written.
INDEX_VERSION = 1
#: Where the scenes of a batch run: a process pool, or a Dask cluster.
Engine = Literal["processes", "dask"]

_INDEX = "index.json"
_PLANES = "planes.json"
_STATUSES = ("ok", "failed", "skipped")
# A reason is one line; an error message can be a page (a COLMAP log, a traceback's text).
_REASON_CHARS = 400
# annotate_scene options the batch decides itself (one scene per worker, seeded, no bars).
_BATCH_OWNED = ("executor", "n_workers", "seed", "progress", "pairs", "on_progress")
# Where the running scenes report their stage (one small JSON file each), and how often.
_PROGRESS = ".symplane-progress"
_PROGRESS_EVERY_S = 0.5
# The reason of a scene not (yet) annotated: the index is rewritten as the scenes finish.
_NOT_YET = "not annotated: the batch is running, or stopped before this scene finished"


@dataclass(frozen=True)
class SceneFolder:
    """One scene of a batch: a saved synthetic scene, or a folder of photos.

    Attributes
    ----------
    name : str
        The folder's path relative to the batch root (``/``-separated); the output folder.
    path : Path
        The folder.
    kind : {"synthetic", "photos"}
        A saved synthetic scene (``scene.json``) or photos.
    reconstruction : Path or None
        For photos: the COLMAP model in ``sparse/0`` or ``sparse/``, if there is one
        (otherwise structure from motion runs).

    Examples
    --------
    >>> SceneFolder("a", Path("root/a"), "photos", None).name
    'a'
    """

    name: str
    path: Path
    kind: Literal["synthetic", "photos"]
    reconstruction: Path | None = None


@dataclass(frozen=True)
class BatchRecord:
    """The outcome of one scene of a batch (one entry of ``index.json``'s ``scenes``).

    Attributes
    ----------
    name : str
        The scene's name (:attr:`SceneFolder.name`).
    status : {"ok", "failed", "skipped"}
        Complete outputs; the annotation raised; not annotated in this run (interrupted).
    reason : str or None
        Why it failed or was skipped, or why an ``ok`` scene has no plane; one line.
    n_planes : int or None
        Planes found (None unless ``ok``).
    source : str or None
        ``"synthetic"``, ``"colmap"`` (a model was found) or ``"sfm"``.
    resumed : bool
        The outputs were complete already and kept (``resume=True``).
    timings : dict
        Seconds: ``"load"`` (with SfM), ``"annotate"``, ``"write"``, ``"total"``.

    Examples
    --------
    >>> r = BatchRecord("a", "ok", n_planes=2, source="synthetic")
    >>> r.to_dict()["planes_json"], BatchRecord.from_dict(r.to_dict()) == r
    ('a/planes.json', True)
    """

    name: str
    status: str
    reason: str | None = None
    n_planes: int | None = None
    source: str | None = None
    resumed: bool = False
    timings: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The record as stored in ``index.json``."""
        return {
            "name": self.name,
            "status": self.status,
            "reason": self.reason,
            "n_planes": self.n_planes,
            "source": self.source,
            "resumed": self.resumed,
            "planes_json": f"{self.name}/{_PLANES}" if self.status == "ok" else None,
            "timings": {k: float(v) for k, v in self.timings.items()},
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> BatchRecord:
        """A record read back from ``index.json`` (see :func:`read_index`).

        Raises :class:`ArgumentTypeError` if ``d`` is not a mapping, :class:`MissingKeyError` if
        it lacks ``name`` or ``status``.
        """
        check_mapping(d, "BatchRecord.from_dict", "d", keys=("name", "status"))
        n = d.get("n_planes")
        return cls(
            name=str(d["name"]),
            status=str(d["status"]),
            reason=None if d.get("reason") is None else str(d["reason"]),
            n_planes=None if n is None else int(n),
            source=None if d.get("source") is None else str(d["source"]),
            resumed=bool(d.get("resumed", False)),
            timings={str(k): float(v) for k, v in dict(d.get("timings") or {}).items()},
        )


# --------------------------------------------------------------------------- discovery
def _reconstruction(folder: Path) -> Path | None:
    for model in (folder / "sparse" / "0", folder / "sparse"):
        if any((model / f"images.{ext}").is_file() for ext in ("bin", "txt")):
            return model
    return None


def _as_scene(folder: Path, name: str) -> SceneFolder | None:
    """``folder`` as a scene, or None when it is neither a synthetic scene nor holds photos."""
    if is_synthetic_folder(folder):
        return SceneFolder(name, folder, "synthetic")
    try:
        photos = any(p.suffix.lower() in IMAGE_SUFFIXES and p.is_file() for p in folder.iterdir())
    except OSError:  # unreadable: not a scene we can annotate; its folder is skipped too
        return None
    return SceneFolder(name, folder, "photos", _reconstruction(folder)) if photos else None


def find_scenes(root: str | Path) -> list[SceneFolder]:
    """The scene folders under ``root``, sorted by name.

    A folder is a scene if it is a saved synthetic scene (it has a ``scene.json``) or holds
    images directly (:data:`~symplane.annotate.IMAGE_SUFFIXES`); the folders inside a scene
    (``rgb/``, ``sparse/``, ...) are not searched. Hidden folders (``.name``) are skipped.
    ``root`` that is itself a scene is the only scene, named after its folder. A symbolic
    link to a folder is followed only when it leads to a folder inside ``root`` (nothing
    outside the folder a batch is given is read); loops are visited once.

    Parameters
    ----------
    root : str or Path
        The folder to search (recursively).

    Returns
    -------
    list of SceneFolder
        By name (the path relative to ``root``), empty when there is none.

    Raises
    ------
    AnnotationInputError
        If ``root`` is not a directory.
    InvalidArgumentError
        If ``root`` is not a path (:class:`ArgumentTypeError`) or is the empty string.

    Shapes
    ------
    - not applicable (a list of folders)

    Examples
    --------
    >>> import tempfile
    >>> root = Path(tempfile.mkdtemp())
    >>> for name in ("b/x.jpg", "a/y.png", "a/sparse/0/images.txt", "notes/readme.txt"):
    ...     (root / name).parent.mkdir(parents=True, exist_ok=True)
    ...     (root / name).touch()
    >>> [(s.name, s.kind, s.reconstruction is not None) for s in find_scenes(root)]
    [('a', 'photos', True), ('b', 'photos', False)]
    """
    base = check_path(root, "find_scenes", "root", file=False)
    if not base.is_dir():
        raise AnnotationInputError(f"find_scenes: {str(base)!r} is not a directory (`root`)")
    itself = _as_scene(base, base.resolve().name)
    if itself is not None:
        return [itself]
    found: list[SceneFolder] = []
    seen: set[Path] = set()
    base_real = base.resolve()
    stack = [base]
    while stack:
        folder = stack.pop()
        real = folder.resolve()
        if real in seen:  # a symbolic link back up the tree
            continue
        seen.add(real)
        try:
            children = sorted(p for p in folder.iterdir() if p.is_dir())
        except OSError:
            continue
        for child in reversed(children):
            if child.name.startswith(".") or not child.resolve().is_relative_to(base_real):
                continue  # hidden, or a link that leads out of the root: never followed
            scene = _as_scene(child, child.relative_to(base).as_posix())
            if scene is not None:
                found.append(scene)
            else:
                stack.append(child)
    return sorted(found, key=lambda s: s.name.split("/"))


def _scene_list(scenes: str | Path | Sequence[str | Path]) -> tuple[list[SceneFolder], Path | None]:
    """The scenes of a root folder (discovered), or of a list of scene folders (checked)."""
    func = "annotate_many"
    if isinstance(scenes, (str, os.PathLike)):
        return find_scenes(check_path(scenes, func, "scenes", file=False)), Path(scenes).resolve()
    out: list[SceneFolder] = []
    for k, item in enumerate(check_items(scenes, func, "scenes")):
        folder = check_path(item, func, f"scenes[{k}]", file=False)
        scene = _as_scene(folder, folder.resolve().name) if folder.is_dir() else None
        if scene is None:
            raise AnnotationInputError(
                f"annotate_many: {str(folder)!r} is not a scene folder (no scene.json, no images)"
            )
        out.append(scene)
    names = [s.name for s in out]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise InvalidArgumentError(f"annotate_many: two scene folders are named {twice[0]!r}")
    return sorted(out, key=lambda s: s.name), None


# --------------------------------------------------------------------------- one scene
@dataclass(frozen=True)
class _SceneJob:
    """Everything a worker needs to annotate one scene and write its outputs."""

    scene: SceneFolder
    out: Path
    viz: bool
    seed: int
    max_image_size: int
    min_registered: int
    options: dict[str, Any]
    progress_file: Path | None = None


class _Reporter:
    """Writes a scene's stage to its progress file, at most every half second per stage."""

    def __init__(self, path: Path | None) -> None:
        self.path = path
        self.last: tuple[str, float] = ("", 0.0)

    def __call__(self, stage: str, done: int, total: int) -> None:
        if self.path is None:
            return
        now = time.monotonic()
        if stage == self.last[0] and done < total and now - self.last[1] < _PROGRESS_EVERY_S:
            return
        self.last = (stage, now)
        text = json.dumps({"stage": stage, "done": int(done), "total": int(total)})
        try:
            write_text_atomic(self.path, text + "\n")
        except OSError:  # progress is a courtesy: never fail a scene over it
            self.path = None

    def close(self) -> None:
        if self.path is not None:
            self.path.unlink(missing_ok=True)


_Iter = Generator[tuple[int, BatchRecord], None, None]
_Run = Callable[[Sequence[_SceneJob]], _Iter]


def _one_line(err: BaseException) -> str:
    text = " ".join(f"{type(err).__name__}: {err}".split())
    return text if len(text) <= _REASON_CHARS else text[: _REASON_CHARS - 3] + "..."


def _annotate_one(job: _SceneJob) -> BatchRecord:
    """Load, annotate and write one scene; any error becomes a ``failed`` record."""
    sc = job.scene
    source = (
        "synthetic" if sc.kind == "synthetic" else "sfm" if sc.reconstruction is None else "colmap"
    )
    t0 = time.perf_counter()
    timings: dict[str, float] = {}
    report = _Reporter(job.progress_file)
    options = dict(job.options)
    depth = options.get("depth", "stereo")
    if isinstance(depth, (str, os.PathLike)) and str(depth) not in ("stereo", "sparse"):
        options["depth"] = sc.path / depth  # a folder of maps inside each scene
    try:
        report("structure from motion" if source == "sfm" else "loading", 0, 1)
        if sc.reconstruction is not None:
            within(sc.path, sc.reconstruction, "annotate_many")  # a model linked from outside
        if isinstance(options.get("depth"), Path) and not Path(depth).is_absolute():
            within(sc.path, options["depth"], "annotate_many")  # depth maps linked from outside
        scene = load_scene_images(
            sc.path,
            reconstruction=sc.reconstruction,
            max_image_size=job.max_image_size,
            min_registered=job.min_registered,
            seed=job.seed,
        )
        t1 = time.perf_counter()
        ann = annotate_scene(scene, executor="serial", seed=job.seed, on_progress=report, **options)
        t2 = time.perf_counter()
        report("writing", 0, 1)
        job.out.mkdir(parents=True, exist_ok=True)
        write_outputs(
            job.out / _PLANES, job.out / "viz" if job.viz else None, scene, annotation=ann
        )
        t3 = time.perf_counter()
    except Exception as err:  # one failing scene never stops the batch
        timings["total"] = time.perf_counter() - t0
        return BatchRecord(sc.name, "failed", _one_line(err), source=source, timings=timings)
    finally:
        report.close()
    timings = {"load": t1 - t0, "annotate": t2 - t1, "write": t3 - t2, "total": t3 - t0}
    why = None if ann.diagnosis is None else ann.diagnosis.message[:_REASON_CHARS]
    return BatchRecord(sc.name, "ok", why, len(ann.annotations), source, False, timings)


def _died(err: BaseException) -> BatchRecord:
    """The record of a scene whose worker died (its name is filled in by the caller)."""
    why = f"the worker stopped while annotating ({_one_line(err)}); run again with --resume"
    return BatchRecord("", "failed", why[:_REASON_CHARS])


# --------------------------------------------------------------------------- the index
def read_index(path: str | Path) -> list[BatchRecord]:
    """The records of an ``index.json`` written by :func:`annotate_many`.

    Parameters
    ----------
    path : str or Path
        The ``index.json`` file, or the batch's output folder.

    Returns
    -------
    list of BatchRecord
        By scene name.

    Raises
    ------
    FileNotFoundError
        If there is no such file.
    InvalidArgumentError
        If ``path`` is not a path (:class:`ArgumentTypeError`) or is the empty string.
    FileFormatError
        If it is not a batch index (format, version) or a record is malformed.

    Shapes
    ------
    - ``len(result)``: the number of scenes the index lists

    Examples
    --------
    >>> rec = BatchRecord("a", "failed", "FileNotFoundError: x")
    >>> out = Path(__import__("tempfile").mkdtemp())
    >>> doc = {"format": INDEX_FORMAT, "version": 1, "scenes": [rec.to_dict()]}
    >>> _ = (out / "index.json").write_text(json.dumps(doc))
    >>> read_index(out) == [rec]
    True
    """
    func = "read_index"
    file = check_path(path, func, "path")
    file = file / _INDEX if file.is_dir() else file
    doc = load_json(file, func, INDEX_SCHEMA)
    return [BatchRecord.from_dict(rec) for rec in doc["scenes"]]


def _check_record(rec: dict[str, Any], at: At) -> None:
    """What a record's status implies: ``ok`` has its planes, the others a reason."""
    ok = rec["status"] == "ok"
    if ok != (rec.get("n_planes") is not None):
        at.fail(
            f"field `{at.key('n_planes').field}` must be an integer exactly when `status` "
            f"is 'ok'; got {rec.get('n_planes')!r} with status {rec['status']!r}"
        )
    planes = rec.get("planes_json")
    if planes is not None and planes != f"{rec['name']}/{_PLANES}":
        at.fail(
            f"field `{at.key('planes_json').field}` must be "
            f"{rec['name'] + '/' + _PLANES!r} or null; got {planes!r}"
        )


def _check_batch_index(doc: dict[str, Any], at: At) -> None:
    names = [rec["name"] for rec in doc["scenes"]]
    if len(set(names)) != len(names):
        twice = sorted({n for n in names if names.count(n) > 1})[0]
        at.fail(f"field `scenes` lists the scene {twice!r} twice")
    counts = doc.get("counts")
    if counts is not None:
        tally = {s: sum(rec["status"] == s for rec in doc["scenes"]) for s in _STATUSES}
        if counts != tally:
            at.fail(f"field `counts` must tally the scenes, {tally}; got {counts}")


# The most planes one scene can have: far above any real scene, far below what breaks a count.
_MAX_PLANES = 10**6
_RECORD_SCHEMA = Obj(
    {"name": Str(name="relative"), "status": Str(_STATUSES)},
    {
        "reason": Nullable(Str()),
        "n_planes": Nullable(Int(low=0, high=_MAX_PLANES)),
        "source": Nullable(Str(("synthetic", "colmap", "sfm"))),
        "resumed": Bool(),
        "planes_json": Nullable(Str(name="relative")),
        "timings": Map(Num(low=0.0)),
    },
    check=_check_record,
)
#: The schema of ``index.json`` (the module docstring), as :func:`read_index` checks it.
INDEX_SCHEMA = Obj(
    {"scenes": Arr(_RECORD_SCHEMA)},
    {
        "root": Nullable(Str()),
        "settings": Obj({}),
        "counts": Obj({s: Int(low=0) for s in _STATUSES}),
    },
    header=(INDEX_FORMAT, INDEX_VERSION),
    check=_check_batch_index,
)


def _write_index(
    out: Path, root: Path | None, settings: Mapping[str, Any], records: Sequence[BatchRecord]
) -> Path:
    counts = {s: sum(r.status == s for r in records) for s in _STATUSES}
    doc = {
        "format": INDEX_FORMAT,
        "version": INDEX_VERSION,
        "root": None if root is None else str(root),
        "settings": dict(settings),
        "counts": counts,
        "scenes": [r.to_dict() for r in records],
    }
    return write_text_atomic(out / _INDEX, json.dumps(doc, indent=1, allow_nan=False) + "\n")


def _previous(out: Path) -> dict[str, BatchRecord]:
    """The records of an earlier batch into ``out``; none when its index is missing or bad."""
    try:
        return {r.name: r for r in read_index(out / _INDEX)}
    except (OSError, SymplaneError):
        return {}


def _kept(job: _SceneJob, previous: BatchRecord | None) -> BatchRecord | None:
    """The ``ok`` record of a scene whose outputs are complete and valid, else None."""
    if previous is not None and previous.status == "failed":
        return None  # its planes.json, if any, is older than its last attempt
    try:
        doc = read_annotation_json(job.out / _PLANES)
    except (OSError, SymplaneError):
        return None
    if job.viz and not (job.out / "viz" / "scene.ply").is_file():
        return None  # written by a batch without viz
    source = previous.source if previous is not None else None
    timings = dict(previous.timings) if previous is not None else {}
    # The reason a scene without planes has, as the run that wrote planes.json recorded it
    # (formatted by Diagnosis, as for a fresh run).
    found = doc.get("diagnosis")
    why = None
    if found is not None:
        why = Diagnosis(found["stage"], found["reason"], found["hint"]).message[:_REASON_CHARS]
    return BatchRecord(
        job.scene.name,
        "ok",
        why,
        n_planes=len(doc["planes"]),
        source=source,
        resumed=True,
        timings=timings,
    )


# --------------------------------------------------------------------------- the batch
def _check_options(options: Mapping[str, Any]) -> dict[str, Any]:
    """The ``annotate_scene`` keywords a batch passes on (it decides the others itself)."""
    import inspect

    allowed = set(inspect.signature(annotate_scene).parameters) - {"scene", *_BATCH_OWNED}
    bad = sorted(set(options) - allowed)
    if bad:
        owned = [k for k in bad if k in _BATCH_OWNED]
        why = (
            f"{owned[0]!r} is decided by the batch (one scene per worker, serially)"
            if owned
            else f"unknown option {bad[0]!r}"
        )
        raise InvalidArgumentError(
            f"annotate_many: {why}; annotate_scene options are {sorted(allowed)}"
        )
    return dict(options)


def _json_value(value: Any) -> Any:
    """``value`` if JSON can hold it as it is, else its ``repr`` (a matcher, settings)."""
    try:
        json.dumps(value, allow_nan=False)
    except (TypeError, ValueError):
        return repr(value)
    return value


def _progress_bar(show: bool, total: int, done: int) -> Any:
    if not show:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, initial=done, desc="scenes", unit="scene")


def _check_run(
    engine: str, dask_address: str | None, workers: int | None, seed: int, sfm: tuple[int, int]
) -> int:
    """Check the batch's own arguments; returns the worker count."""
    func = "annotate_many"
    check_int(sfm[0], func, "max_image_size", low=16)  # as SiftMatcher's working image
    check_int(sfm[1], func, "min_registered", low=1)
    if not isinstance(engine, str) or engine not in ("processes", "dask"):
        raise InvalidArgumentError(
            f"{func}: `engine` must be 'processes' or 'dask'; got {engine!r}"
        )
    if dask_address is not None and not isinstance(dask_address, str):
        raise ArgumentTypeError(
            f"{func}: `dask_address` must be a scheduler address (str) or None; got "
            f"{type(dask_address).__name__}"
        )
    if dask_address is not None and engine != "dask":
        raise InvalidArgumentError(f"{func}: `dask_address` needs engine='dask'")
    check_workers(workers, func, "workers")
    check_int(seed, func, "seed", low=0)
    return workers if workers is not None else min(4, os.cpu_count() or 1)


def annotate_many(
    scenes: str | Path | Sequence[str | Path],
    out_dir: str | Path,
    *,
    engine: Engine = "processes",
    dask_address: str | None = None,
    resume: bool = False,
    viz: bool = False,
    workers: int | None = None,
    seed: int = 0,
    progress: bool = True,
    max_image_size: int = 1600,
    min_registered: int = 2,
    **options: Any,
) -> list[BatchRecord]:
    """Annotate many scenes: one ``planes.json`` per scene and an ``index.json``.

    Each scene is loaded (:func:`~symplane.annotate.load_scene_images`: a saved synthetic
    scene, photos with their COLMAP model in ``sparse/0`` or ``sparse/``, or photos alone,
    which go through deterministic structure from motion), annotated serially
    (:func:`~symplane.annotate.annotate_scene`) and written by a worker; the scenes run in
    parallel. The layout, the index schema and the guarantees are in the module docstring.

    Parameters
    ----------
    scenes : str, Path or sequence of them
        A root folder whose scene folders are annotated (:func:`find_scenes`; a scene's name
        is its path relative to the root), or the scene folders themselves (named after
        their folders, which must differ). Scenes inside ``out_dir`` are left out.
    out_dir : str or Path
        The output folder (created).
    engine : {"processes", "dask"}
        A process pool of ``workers`` processes tied to this one (default), or Dask
        (``pip install 'symplane[dask]'``).
    dask_address : str, optional
        The scheduler of an existing Dask cluster (e.g. ``"tcp://host:8786"``); its workers
        must see ``scenes`` and ``out_dir`` at the same paths (they write the outputs).
        Default: a ``distributed.LocalCluster`` of ``workers`` single-threaded processes,
        started for the run and closed after it.
    resume : bool
        Keep the scenes whose outputs are complete and valid (``planes.json`` reads back,
        ``viz/`` is there when asked for, and the earlier index does not say the scene
        failed); they are ``ok`` with ``resumed`` set. The others are annotated again.
    viz : bool
        Also write ``<scene>/viz/`` (overlays, ``scene.glb``, ``scene.ply``).
    workers : int, optional
        Scenes at a time (default ``min(4, cpu_count)``); ignored with ``dask_address``.
    seed : int
        Seed of every scene (SfM, matching, RANSAC, vocabulary).
    progress : bool
        A progress bar over the scenes (tqdm).
    max_image_size : int
        Longest image side of structure from motion.
    min_registered : int
        Fewest registered photos accepted.
    **options
        Passed to :func:`~symplane.annotate.annotate_scene` (``matcher``, ``n_neighbors``,
        ``min_pairs``, ``dihedral``, ...); ``executor``, ``n_workers``, ``seed``,
        ``progress`` and ``pairs`` are the batch's. They travel to the workers, so they
        must pickle (a custom matcher too).

    Returns
    -------
    list of BatchRecord
        One per scene, by name: the ``scenes`` of ``index.json``.

    Raises
    ------
    AnnotationInputError
        If ``scenes`` is not a folder, or a listed folder is not a scene.
    InvalidArgumentError
        On a bad argument or option (nothing is written then).
    ImportError
        If the engine or the progress bar needs a missing dependency.
    OSError
        If a local Dask cluster did not start in three attempts (a worker killed while
        starting, say); one line says why.
    KeyboardInterrupt
        After an interrupt: the workers are stopped and the index says which scenes were
        ``skipped``.

    Shapes
    ------
    - not applicable (one record per scene)

    Examples
    --------
    >>> pytest = __import__("pytest")
    >>> _ = pytest.importorskip("trimesh"), pytest.importorskip("cv2")
    >>> import tempfile
    >>> from symplane.synthetic import make_scene, render_views, save_scene
    >>> root = Path(tempfile.mkdtemp())
    >>> for kind in ("facade", "tower"):
    ...     sc = make_scene(kind, seed=0)
    ...     _ = save_scene(root / kind, sc, render_views(sc, 4, size=(180, 240), seed=0))
    >>> records = annotate_many(root, root / "out", workers=2, progress=False)
    >>> [(r.name, r.status, r.n_planes) for r in records]
    [('facade', 'ok', 1), ('tower', 'ok', 2)]
    >>> sorted(p.name for p in (root / "out").iterdir())
    ['facade', 'index.json', 'tower']
    """
    n_workers = _check_run(
        engine, dask_address, workers, seed=seed, sfm=(max_image_size, min_registered)
    )
    for flag, value in (("resume", resume), ("viz", viz), ("progress", progress)):
        check_bool(value, "annotate_many", flag)
    opts = _check_options(options)
    out = check_path(out_dir, "annotate_many", "out_dir", file=False)
    run = _engine(engine, n_workers, dask_address)
    found, root = _scene_list(scenes)
    out_real = out.resolve()
    found = [s for s in found if not s.path.resolve().is_relative_to(out_real)]
    jobs = [
        _SceneJob(
            s,
            out / s.name,
            viz,
            seed,
            max_image_size,
            min_registered,
            opts,
            out / _PROGRESS / f"{k}.json",
        )
        for k, s in enumerate(found)
    ]
    settings = {
        "seed": seed,
        "viz": viz,
        "max_image_size": max_image_size,
        "min_registered": min_registered,
        "options": {k: _json_value(v) for k, v in sorted(opts.items())},
    }
    out.mkdir(parents=True, exist_ok=True)
    return _run_batch(jobs, out, root, settings=settings, resume=resume, progress=progress, run=run)


def _engine(engine: str, workers: int, address: str | None) -> _Run:
    """The engine's runner: scenes in, ``(index, record)`` out as they finish."""

    def records(results: Generator[tuple[int, BatchRecord | BaseException], None, None]) -> _Iter:
        try:
            for i, res in results:
                yield i, res if isinstance(res, BatchRecord) else _died(res)
        finally:
            results.close()

    if engine == "dask":
        import_distributed("annotate_many")  # before anything is written
        return lambda jobs: records(run_dask(_annotate_one, jobs, workers, address=address))
    return lambda jobs: records(run_processes(_annotate_one, jobs, workers))


def _run_batch(
    jobs: Sequence[_SceneJob],
    out: Path,
    root: Path | None,
    settings: Mapping[str, Any],
    resume: bool,
    progress: bool,
    run: _Run,
) -> list[BatchRecord]:
    """Clean up, keep what is complete (``resume``), run the rest, keep the index current."""
    previous = _previous(out) if resume else {}
    remove_leftovers(out)
    for job in jobs:  # a killed batch's staging folders and temporary files
        remove_leftovers(job.out)
        remove_leftovers(job.out / "viz")
    pending = BatchRecord("", "skipped", _NOT_YET)
    records = [replace(pending, name=j.scene.name) for j in jobs]
    todo: list[int] = []
    for i, job in enumerate(jobs):
        kept = _kept(job, previous.get(job.scene.name)) if resume else None
        if kept is not None:
            records[i] = kept
        else:
            todo.append(i)
    _write_index(out, root, settings, records=records)
    if not todo:
        return records
    progress_dir = out / _PROGRESS
    shutil.rmtree(progress_dir, ignore_errors=True)  # a killed batch's
    progress_dir.mkdir()
    bar = _progress_bar(progress, len(jobs), len(jobs) - len(todo))
    finished: set[int] = set()
    watch = _Watcher(bar, [jobs[i] for i in todo], finished) if bar is not None else None
    results = run([jobs[i] for i in todo])
    try:
        for k, rec in results:
            finished.add(k)
            records[todo[k]] = replace(rec, name=jobs[todo[k]].scene.name)
            _write_index(out, root, settings, records=records)
            if bar is not None:
                bar.update(1)
    except BaseException:
        results.close()  # stops the workers (a pool's are killed; see the module docstring)
        for k in set(range(len(todo))) - finished:  # what the killed workers were writing
            remove_leftovers(jobs[todo[k]].out)
            remove_leftovers(jobs[todo[k]].out / "viz")
            remove_leftovers(jobs[todo[k]].out / "depth")
        raise
    finally:
        if watch is not None:
            watch.stop()
        if bar is not None:
            bar.close()
        shutil.rmtree(progress_dir, ignore_errors=True)
    return records


class _Watcher:
    """A thread that shows the stage of each running scene beside the progress bar."""

    def __init__(self, bar: Any, jobs: Sequence[_SceneJob], finished: set[int]) -> None:
        self.bar, self.jobs, self.finished = bar, list(jobs), finished
        self.done = threading.Event()
        self.thread = threading.Thread(target=self._run, name="symplane-progress", daemon=True)
        self.thread.start()

    def line(self) -> str:
        """``scene: stage done/total`` for every running scene that reported, ``; ``-joined."""
        parts = []
        for k, job in enumerate(self.jobs):
            if k in self.finished or job.progress_file is None:
                continue
            try:
                rec = json.loads(job.progress_file.read_text())
                stage, done, total = str(rec["stage"]), int(rec["done"]), int(rec["total"])
            except (OSError, ValueError, KeyError, TypeError):
                continue  # not started, just finished, or being replaced
            where = f"{stage} {done}/{total}" if total > 1 else stage
            parts.append(f"{job.scene.name}: {where}")
        return "; ".join(parts)

    def _run(self) -> None:
        while not self.done.wait(_PROGRESS_EVERY_S):
            self.bar.set_postfix_str(self.line(), refresh=True)

    def stop(self) -> None:
        self.done.set()
        self.thread.join()
