"""Saving and loading rendered scenes as a folder of PNG, NPY and JSON files.

Layout of a scene folder (format ``"symplane-synthetic-scene"``, version 1)::

    <scene>/
        scene.json              metadata, planes, cameras, per-view visibility (below)
        rgb/<view>.png          colour image, 8-bit RGB PNG, (H, W, 3)
        depth/<view>.npy        z-depth in the camera frame (OpenCV), float32 (H, W), 0 = invalid
        valid/<view>.png        valid-depth mask, 8-bit grayscale PNG, 0 or 255
        faces/<view>.npy        scene-mesh face index per pixel, int32 (H, W), -1 = background

``scene.json`` holds ``format``, ``version``, ``kind``, ``seed``, ``scale``, ``center``,
``n_building_faces``, ``world_from_local`` (4×4), ``planes_world`` (one ``[nx, ny, nz, d]``
per plane, n·x + d = 0), ``visibility`` (the thresholds used), ``params`` (the sampled
building parameters) and ``views``: a list of
``{"name", "height", "width", "K" (3×3), "cam_from_world" (4×4), "planes_cam", "visible"}``.
The mesh itself is not stored: ``make_scene(kind, seed=seed)`` rebuilds it exactly.

PNG files are written and read with the standard library (zlib) only.
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple, overload

import numpy as np
import numpy.typing as npt

from .._internal.checks import check_bool, check_instance
from .._internal.io import (
    Fields,
    atomic_open,
    check_image_size,
    check_path,
    load_npy,
    read_png,
    within,
    write_png,
    write_text_atomic,
)
from .._internal.jsondoc import Arr, At, Bool, Int, Num, Obj, Spec, Str, load_json
from .._internal.types import FloatArray
from ..camera import Camera
from ..errors import ArgumentTypeError, InvalidArgumentError, SymplaneError
from ..plane import Plane
from .render import View
from .scenes import Scene

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "SavedScene",
    "ViewDataset",
    "ViewSample",
    "load_scene",
    "read_png",
    "save_scene",
    "write_png",
]

#: The ``format`` field of ``scene.json``.
FORMAT = "symplane-synthetic-scene"
#: The layout version written by :func:`save_scene`.
FORMAT_VERSION = 1


# --------------------------------------------------------------------------- scenes
@dataclass(frozen=True, eq=False)
class SavedScene:
    """A rendered scene loaded from disk (see the module docstring for the layout).

    Attributes
    ----------
    root : Path
        The scene folder.
    kind : str
        The scene kind.
    seed : int
        The scene seed (``make_scene(kind, seed=seed)`` rebuilds the mesh).
    planes : Plane
        Symmetry planes in world coordinates.
    views : list of View
        The views, in saved order.
    metadata : dict
        The full ``scene.json``.

    Shapes
    ------
    - ``planes``: ``(P,)``

    Examples
    --------
    >>> pytest = __import__("pytest"); _ = pytest.importorskip("trimesh")
    >>> import tempfile
    >>> from symplane.synthetic import load_scene, make_scene, render_views, save_scene
    >>> scene = make_scene("octagon", seed=0)
    >>> saved = load_scene(save_scene(tempfile.mkdtemp() + "/o", scene,
    ...                               render_views(scene, 2, size=16, seed=0)))
    >>> saved.kind, saved.seed, [v.name for v in saved.views]
    ('octagon', 0, ['view_0000', 'view_0001'])
    >>> bool(saved.planes.isclose(scene.planes).all())
    True
    """

    root: Path
    kind: str
    seed: int
    planes: Plane[npt.NDArray[Any]]
    views: list[View]
    metadata: dict[str, Any]


def _view_record(view: View) -> dict[str, Any]:
    return {
        "name": view.name,
        "height": view.height,
        "width": view.width,
        "K": np.asarray(view.K).tolist(),
        "cam_from_world": np.asarray(view.cam_from_world).tolist(),
        "planes_cam": np.asarray(view.planes_cam.as_numpy().equation).tolist(),
        "visible": [bool(b) for b in view.visible],
    }


def save_scene(
    path: str | Path,
    scene: Scene,
    views: Sequence[View],
    *,
    visibility: dict[str, Any] | None = None,
    overwrite: bool = False,
) -> Path:
    """Save rendered views of a scene as a folder (layout in the module docstring).

    Parameters
    ----------
    path : str or Path
        The scene folder (created).
    scene : Scene
        The scene the views were rendered from.
    views : sequence of View
        The views; their names must be unique file-name stems.
    visibility : dict, optional
        The visibility thresholds used, recorded in ``scene.json`` (default: the defaults of
        :func:`~symplane.synthetic.render_view`).
    overwrite : bool
        Allow writing into a folder that already has a ``scene.json``.

    Returns
    -------
    Path
        The folder.

    Shapes
    ------
    - per view: ``rgb/*.png`` ``(H, W, 3)``; ``depth/*.npy``, ``valid/*.png``, ``faces/*.npy``
      ``(H, W)``

    Raises
    ------
    FileExistsError
        If the folder holds a scene and ``overwrite`` is False.
    ValueError
        If ``views`` is empty or names repeat or are not plain file names.

    Examples
    --------
    >>> pytest = __import__("pytest"); _ = pytest.importorskip("trimesh")
    >>> import tempfile
    >>> from symplane.synthetic import make_scene, render_views, save_scene
    >>> scene = make_scene("facade", seed=0)
    >>> root = save_scene(tempfile.mkdtemp() + "/s", scene, render_views(scene, 1, size=16, seed=0))
    >>> sorted(p.name for p in root.iterdir()), [p.name for p in (root / "rgb").iterdir()]
    (['depth', 'faces', 'rgb', 'scene.json', 'valid'], ['view_0000.png'])
    """
    func = "save_scene"
    root = check_path(path, func, file=False, empty=True)
    check_instance(scene, Scene, func, name="scene")
    _check_views(views, func)
    if visibility is not None and not isinstance(visibility, Mapping):
        raise ArgumentTypeError(
            f"{func}: `visibility` must be a dict or None; got {type(visibility).__name__}"
        )
    check_bool(overwrite, func, "overwrite")
    names = [v.name for v in views]
    if len(set(names)) != len(names):
        raise InvalidArgumentError(f"{func}: view names must be unique; got {names}")
    for n in names:
        if not n or Path(n).name != n or n.startswith("."):
            raise InvalidArgumentError(f"{func}: view names must be plain file names; got {n!r}")
    if (root / "scene.json").exists() and not overwrite:
        raise FileExistsError(f"{func}: {str(root)!r} already holds a scene; pass overwrite=True")
    for sub in ("rgb", "depth", "valid", "faces"):
        (root / sub).mkdir(parents=True, exist_ok=True)
    for v in views:
        write_png(root / "rgb" / f"{v.name}.png", v.rgb)
        _save_npy(root / "depth" / f"{v.name}.npy", np.asarray(v.depth, dtype=np.float32))
        write_png(root / "valid" / f"{v.name}.png", np.where(v.valid, 255, 0).astype(np.uint8))
        _save_npy(root / "faces" / f"{v.name}.npy", np.asarray(v.face_index, dtype=np.int32))
    vis = visibility or {"crop": 0.8, "min_pixels": "ceil(1000*H*W/1e6)", "min_side_fraction": 0.05}
    meta = {
        "format": FORMAT,
        "version": FORMAT_VERSION,
        "kind": scene.kind,
        "seed": int(scene.seed),
        "scale": float(scene.scale),
        "center": np.asarray(scene.center).tolist(),
        "n_building_faces": int(scene.n_building_faces),
        "world_from_local": np.asarray(scene.world_from_local).tolist(),
        "planes_world": np.asarray(scene.planes.as_numpy().equation).tolist(),
        "visibility": vis,
        "params": scene.params,
        "views": [_view_record(v) for v in views],
    }
    # Written last, and atomically: a folder with a scene.json holds a complete scene.
    write_text_atomic(root / "scene.json", json.dumps(meta, indent=1, default=_jsonable))
    return root


def _check_views(views: Any, func: str) -> None:
    """A non-empty sequence of :class:`View` (a str or a dict is not a sequence of views)."""
    if not isinstance(views, Sequence) or isinstance(views, str):
        raise ArgumentTypeError(
            f"{func}: `views` must be a sequence of View; got {type(views).__name__}"
        )
    if not views:
        raise InvalidArgumentError(f"{func}: `views` must hold at least one view; got 0")
    for i, v in enumerate(views):
        check_instance(v, View, func, name=f"views[{i}]")


def _save_npy(path: Path, array: npt.NDArray[Any]) -> None:
    with atomic_open(path, "wb") as fh:
        np.save(fh, array)


def _jsonable(value: Any) -> Any:
    """JSON fallback for numpy scalars and arrays."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise ArgumentTypeError(f"save_scene: cannot store a {type(value).__name__} in scene.json")


def _read_meta(root: Path, func: str = "load_scene") -> Fields:
    """``scene.json`` of ``root``, checked against :data:`SCENE_SCHEMA`."""
    path = root / "scene.json"
    if not path.is_file():
        raise FileNotFoundError(f"{func}: no scene.json in {str(root)!r}")
    within(root, path, func)
    return Fields(load_json(path, func, SCENE_SCHEMA), path, func)


_NUM = Num()


def camera_fields(name: Str) -> dict[str, Spec]:
    """The fields of a camera record that :func:`check_camera_record` reads, in this order.

    ``name`` is the rule of the record's ``name`` field (a plain name for a view of
    ``scene.json``); the numbers are finite (:class:`~symplane._internal.jsondoc.Num`).
    """
    return {
        "name": name,
        "height": Int(low=1),
        "width": Int(low=1),
        "K": Arr(Arr(_NUM, 3), 3),
        "cam_from_world": Arr(Arr(_NUM, 4), 4),
    }


def check_camera_record(rec: dict[str, Any], at: At) -> None:
    """A record's ``K``, ``cam_from_world``, ``height`` and ``width`` make a valid camera.

    The cross-field check of the view records of ``scene.json`` and the image records of
    ``planes.json``: positive focal lengths and last row ``[0, 0, 1]`` (a singular ``K`` is
    refused), a rigid pose, and at most :data:`symplane.errors.MAX_IMAGE_PIXELS` pixels. The
    message names the file, the field and the view.
    """
    what = f"`{at.field}` ({rec.get('name')!r})"
    check_image_size(rec["height"], rec["width"], f"{at.func}: {at.path!r}: {what}")
    try:
        Camera(
            np.array(rec["K"], np.float64),
            np.array(rec["cam_from_world"], np.float64),
            rec["height"],
            rec["width"],
        )
    except SymplaneError as err:
        at.fail(f"{what} is not a valid camera: {err}")


def _nonzero_normals(rows: list[list[float]], at: At) -> None:
    for i, row in enumerate(rows):
        if not any(v != 0 for v in row[:3]):
            at.fail(f"field `{at.field}` has a plane with a zero normal (row {i})")


def _check_view(rec: dict[str, Any], at: At) -> None:
    _nonzero_normals(rec["planes_cam"], at.key("planes_cam"))
    if len(rec["visible"]) != len(rec["planes_cam"]):
        at.fail(
            f"field `{at.key('visible').field}` must hold one flag per plane of planes_cam "
            f"({len(rec['planes_cam'])}); got {len(rec['visible'])}"
        )
    check_camera_record(rec, at)


def _check_scene(doc: dict[str, Any], at: At) -> None:
    _nonzero_normals(doc["planes_world"], at.key("planes_world"))
    names = [v["name"] for v in doc["views"]]
    if len(set(names)) != len(names):
        twice = sorted({n for n in names if names.count(n) > 1})[0]
        at.fail(f"field `views` names the view {twice!r} twice")


_VIEW_SCHEMA = Obj(
    {
        **camera_fields(Str(name="plain")),
        "planes_cam": Arr(Arr(_NUM, 4)),
        "visible": Arr(Bool()),
    },
    check=_check_view,
)
#: The schema of ``scene.json`` (the module docstring), as :func:`load_scene` checks it.
SCENE_SCHEMA = Obj(
    {
        "kind": Str(),
        "seed": Int(),
        "n_building_faces": Int(low=0),
        "planes_world": Arr(Arr(_NUM, 4)),
        "views": Arr(_VIEW_SCHEMA),
    },
    {
        "scale": Num(low=0.0, strict_low=True),
        "center": Arr(_NUM, 3),
        "world_from_local": Arr(Arr(_NUM, 4), 4),
    },
    header=(FORMAT, FORMAT_VERSION),
    check=_check_scene,
)


def _planes(fields: Fields, key: str) -> Plane[npt.NDArray[Any]]:
    eq = fields.array(key, (None, 4))
    norms = np.linalg.norm(eq[:, :3], axis=1)
    if not (norms > 0).all():  # Plane would reject it, without naming the file
        fields.fail(f"field `{fields.where}{key}` has a plane with a zero normal")
    return Plane(eq[:, :3], eq[:, 3])


# The files of a view: folder and suffix.
_VIEW_FILES = (("rgb", "png"), ("depth", "npy"), ("valid", "png"), ("faces", "npy"))


class _ViewMeta(NamedTuple):
    name: str
    size: tuple[int, int]
    K: FloatArray
    cam_from_world: FloatArray
    planes: Plane[npt.NDArray[Any]]
    visible: npt.NDArray[np.bool_]


def _view_meta(rec: Fields) -> _ViewMeta:
    """One view record, checked: its name stays inside the folder, its size bounds the files."""
    name = rec.file_name("name")
    size = (rec.int_("height", minimum=1), rec.int_("width", minimum=1))
    check_image_size(*size, f"{rec.func}: {rec.path!r}: view {name!r}")
    planes = _planes(rec, "planes_cam")
    visible = rec.array("visible", (len(planes),), kind="bool")
    return _ViewMeta(
        name, size, rec.array("K", (3, 3)), rec.array("cam_from_world", (4, 4)), planes, visible
    )


def _load_view(root: Path, rec: Fields, n_building_faces: int) -> View:
    m = _view_meta(rec)
    func = rec.func
    files = {sub: root / sub / f"{m.name}.{ext}" for sub, ext in _VIEW_FILES}
    for file in files.values():
        within(root, file, func)
    rgb = read_png(files["rgb"], size=m.size)
    depth = load_npy(files["depth"], func, shape=m.size, kinds="f")
    valid_png = read_png(files["valid"], size=m.size)
    faces = load_npy(files["faces"], func, shape=m.size, kinds="iu")
    if rgb.ndim != 3 or valid_png.ndim != 2:
        rec.fail(f"view {m.name!r}: rgb/ must hold an RGB PNG and valid/ a grayscale PNG")
    valid = valid_png > 127
    faces = faces.astype(np.int64)
    try:
        return View(
            rgb=rgb,
            depth=depth.astype(np.float64),
            valid=valid,
            K=m.K,
            cam_from_world=m.cam_from_world,
            planes_cam=m.planes,
            visible=m.visible,
            face_index=faces,
            building=valid & (faces >= 0) & (faces < n_building_faces),
            name=m.name,
        )
    except SymplaneError as err:  # e.g. a pose that is not rigid
        rec.fail(f"view {m.name!r}: {err}")


def load_scene(path: str | Path) -> SavedScene:
    """Load a scene folder written by :func:`save_scene` (all views, eagerly).

    Parameters
    ----------
    path : str or Path
        The scene folder.

    Returns
    -------
    SavedScene
        Planes, views and metadata.

    Shapes
    ------
    - ``planes``: ``(P,)``; each view as in :class:`~symplane.synthetic.View` (depth is
      float32 precision, returned as float64).

    Raises
    ------
    FileNotFoundError
        If there is no ``scene.json`` or a view's file is missing.
    FileFormatError
        If the format or version is not one this version reads, a field of ``scene.json`` has
        the wrong type or value, a view name would leave the folder, or a view's PNG or NPY
        file is truncated, corrupt or of another size than its record declares (checked from
        the file header, before anything is allocated).

    Examples
    --------
    >>> import tempfile
    >>> from symplane.synthetic import load_scene
    >>> load_scene(tempfile.mkdtemp())
    Traceback (most recent call last):
    ...
    FileNotFoundError: load_scene: no scene.json in '...'
    >>> pytest = __import__("pytest"); _ = pytest.importorskip("trimesh")
    >>> from symplane.synthetic import make_scene, render_views, save_scene
    >>> scene = make_scene("tower", seed=1)
    >>> root = save_scene(tempfile.mkdtemp() + "/t", scene, render_views(scene, 1, size=16, seed=0))
    >>> loaded = load_scene(root)
    >>> loaded.kind, len(loaded.views), loaded.views[0].rgb.shape, loaded.planes.shape
    ('tower', 1, (16, 16, 3), (4,))
    """
    root = check_path(path, "load_scene", file=False, empty=True)
    meta = _read_meta(root)
    nb = meta.int_("n_building_faces")
    return SavedScene(
        root=root,
        kind=meta.str_("kind"),
        seed=meta.int_("seed"),
        planes=_planes(meta, "planes_world"),
        views=[_load_view(root, meta.item("views", i), nb) for i in range(len(meta.doc["views"]))],
        metadata=meta.doc,
    )


class ViewSample(NamedTuple):
    """One item of a :class:`ViewDataset`: a view and its scene's world planes.

    Parameters
    ----------
    view : View
        The view (image, depth, masks, camera, planes in the camera frame, visibility).
    planes_world : Plane
        The scene's planes in world coordinates.
    kind : str
        The scene kind.
    scene_dir : Path
        The scene folder.

    Shapes
    ------
    - ``planes_world``: ``(P,)``

    Examples
    --------
    >>> from symplane.synthetic import ViewSample
    >>> ViewSample._fields
    ('view', 'planes_world', 'kind', 'scene_dir')
    """

    view: View
    planes_world: Plane[npt.NDArray[Any]]
    kind: str
    scene_dir: Path


class ViewDataset(Sequence[ViewSample]):
    """A torch-free, lazily loading sequence over every view of every scene folder under a root.

    ``root`` may itself be a scene folder, or contain scene folders at any depth (each
    recognised by its ``scene.json``); they are visited in sorted path order. Items load from
    disk on access, so the dataset is cheap to build and can be wrapped by any training loop
    (``torch.utils.data.Dataset`` only needs ``__len__`` and ``__getitem__``).

    Parameters
    ----------
    root : str or Path
        The folder to index.

    Raises
    ------
    FileNotFoundError
        If no ``scene.json`` is found under ``root``.

    Shapes
    ------
    - ``len(dataset)``: the total number of views; ``dataset[i].view.rgb``: ``(H, W, 3)``

    Examples
    --------
    >>> pytest = __import__("pytest"); _ = pytest.importorskip("trimesh")
    >>> import tempfile
    >>> from symplane.synthetic import ViewDataset, make_scene, render_views, save_scene
    >>> root = tempfile.mkdtemp()
    >>> for i, kind in enumerate(["facade", "hall"]):
    ...     s = make_scene(kind, seed=i)
    ...     _ = save_scene(f"{root}/{kind}", s, render_views(s, 2, size=16, seed=i))
    >>> data = ViewDataset(root)
    >>> len(data), data[3].kind, data[3].planes_world.shape
    (4, 'hall', (2,))
    """

    def __init__(self, root: str | Path) -> None:
        base = check_path(root, "ViewDataset", "root", file=False, empty=True)
        files = sorted(base.rglob("scene.json"))
        if not files:
            raise FileNotFoundError(f"ViewDataset: no scene.json under {str(base)!r}")
        self._index: list[tuple[Path, Fields, int]] = []
        self._meta: dict[Path, Fields] = {}
        for f in files:
            meta = _read_meta(f.parent, "ViewDataset")
            self._meta[f.parent] = meta
            for i in range(len(meta.doc["views"])):
                self._index.append((f.parent, meta, i))

    def __len__(self) -> int:
        return len(self._index)

    @overload
    def __getitem__(self, index: int) -> ViewSample: ...

    @overload
    def __getitem__(self, index: slice) -> list[ViewSample]: ...

    def __getitem__(self, index: int | slice) -> ViewSample | list[ViewSample]:
        if isinstance(index, slice):
            return [self[i] for i in range(*index.indices(len(self)))]
        if not -len(self) <= index < len(self):
            raise IndexError(f"ViewDataset: index {index} out of range for {len(self)} views")
        scene_dir, meta, i = self._index[index]
        view = _load_view(scene_dir, meta.item("views", i), meta.int_("n_building_faces"))
        return ViewSample(view, _planes(meta, "planes_world"), meta.str_("kind"), scene_dir)

    def __iter__(self) -> Iterator[ViewSample]:
        for i in range(len(self)):
            yield self[i]

    @property
    def scenes(self) -> list[Path]:
        """The scene folders found, in order."""
        return list(self._meta)
