"""The fuzz registry: one cheap *valid* call per public callable, and its arguments.

Each :class:`Entry` names a public callable by its public import path (``target``), builds a
fresh dict of valid arguments (``build``, small inputs, a few milliseconds), says how to call it
(``call``; by default ``target(**args)``, or ``args.pop("self").<method>(**args)`` for methods)
and lists the arguments to spoil (``args``), each with its kind:

==========  ===============================================================================
kind        what it is / which faults apply (see ``faults.py``)
==========  ===============================================================================
array       a numpy array argument (shape, value, geometry, dtype, container faults)
tensor      a torch-only tensor argument (torch modules): the same, with torch dtypes
plane       a :class:`symplane.Plane` argument
mapping     a dict argument as a whole (e.g. a head's outputs); its entries are further
            arguments named ``outputs.sdf``
seq         a sequence argument; ``element`` gives the kind of its items (faults on the first)
object      a library object (a scene, a frame, a sample, a matcher, a figure axis)
int, float, bool, str, seed, size, tuple, path, dtype, device, callable
            scalar options (``faults.option_faults``)
==========  ===============================================================================

A dotted argument name is a path into the arguments: ``outputs.sdf`` is key ``sdf`` of the
mapping ``outputs``, ``targets.0.sdf`` key ``sdf`` of the first item of ``targets``.

``torch=True`` says the callable takes torch tensors for its arrays: the torch dtype faults then
run with every array argument converted to a float64 tensor (planes with ``as_torch``).
``nan_ok`` lists result paths (``fnmatch`` patterns over ``/``-joined paths such as
``result/geodesic/value``) where NaN is documented, e.g. a metric without ground truth.
``requires`` names optional dependencies; the entry is skipped when one is missing.

Entries are grouped by module; an entry's ``name`` is the test id prefix, so
``pytest tests/fuzz -k camera.flip_pixels`` runs one function. A name may carry an ``@variant``
suffix when one callable has several valid call shapes (e.g. ``visible_planes@point_map``).
"""

from __future__ import annotations

import functools
import importlib
import importlib.util
import shutil
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import symplane as sp
from symplane import Plane, Similarity

# ------------------------------------------------------------------------------------ entries


@dataclass(frozen=True)
class Arg:
    """One argument to spoil: its (dotted) name, its kind and other names a message may use."""

    name: str
    kind: str = "array"
    element: str | None = None
    aliases: tuple[str, ...] = ()

    @property
    def names(self) -> set[str]:
        """Names that count as naming this argument in an error message."""
        parts = [p for p in self.name.split(".") if not p.isdigit()]
        return {parts[0], parts[-1], self.name, *self.aliases}


@dataclass(frozen=True)
class Entry:
    """A public callable with a cheap valid call; see the module docstring."""

    name: str
    target: str
    build: Callable[[], dict[str, Any]]
    args: tuple[Arg, ...]
    call: Callable[..., Any] | None = None
    torch: bool = False
    requires: tuple[str, ...] = ()
    nan_ok: tuple[str, ...] = ()
    timeout: float = 5.0
    extra_names: tuple[str, ...] = field(default=())

    def resolve(self) -> Any:
        """The public object ``target`` names."""
        return resolve(self.target)

    def invoke(self, args: dict[str, Any]) -> Any:
        """Call the target with ``args`` (a fresh dict, consumed)."""
        if self.call is not None:
            return self.call(**args)
        if "self" in args:
            owner = args.pop("self")
            return getattr(owner, self.target.rsplit(".", 1)[1])(**args)
        return self.resolve()(**args)

    @property
    def function_names(self) -> set[str]:
        """Names that count as naming the function in an error message."""
        base = self.name.split("@")[0]
        parts = base.split(".")
        out = {parts[-1], base, *self.extra_names}
        if len(parts) >= 2 and parts[-2][:1].isupper():  # a method: also the class
            out.add(parts[-2])
            out.add(f"{parts[-2]}.{parts[-1]}")
        return out

    def missing(self) -> list[str]:
        """Optional dependencies of this entry that are not installed."""
        return [m for m in self.requires if importlib.util.find_spec(m) is None]


def resolve(path: str) -> Any:
    """Import ``a.b.c.Name.attr``: the longest importable module prefix, then attributes."""
    parts = path.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj: Any = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for p in parts[i:]:
            obj = getattr(obj, p)
        return obj
    raise ImportError(path)


def _args(spec: str) -> tuple[Arg, ...]:
    """Parse ``"points weights:array plane:plane rtol:float tokens:seq/tensor K~intrinsics"``."""
    out = []
    for token in spec.split():
        token, _, alias = token.partition("~")
        name, _, kind = token.partition(":")
        kind, _, element = (kind or "array").partition("/")
        out.append(Arg(name, kind, element or None, tuple(a for a in alias.split(",") if a)))
    return tuple(out)


ENTRIES: list[Entry] = []


def entry(name: str, target: str, args: str, **kw: Any) -> Callable[[Callable[[], Any]], Any]:
    """Register the decorated builder as the valid call of ``target``."""

    def register(build: Callable[[], dict[str, Any]]) -> Callable[[], dict[str, Any]]:
        ENTRIES.append(Entry(name, target, build, _args(args), **kw))
        return build

    return register


# ------------------------------------------------------------------------------------ data

# Small, well-conditioned data shared by the builders (read-only, so no call can change them).
_rng = np.random.default_rng(0)
PTS = _rng.normal(size=(12, 3)) * [1.0, 2.0, 0.5] + np.array([0.3, -0.2, 1.0])
MIRROR = Plane([1.0, 0.2, 0.0], -0.1)
SRC = MIRROR.reflect(PTS) + 0.01 * _rng.normal(size=(12, 3))
SDF = MIRROR.signed_distance(PTS) + 0.01 * _rng.normal(size=12)
WEIGHTS = _rng.uniform(0.5, 1.5, size=12)
NORMALS3 = np.eye(3) + 0.05 * _rng.normal(size=(3, 3))
PMAP = _rng.normal(size=(4, 5, 3)) + np.array([0.0, 0.0, 3.0])
VALID45 = np.ones((4, 5), bool)
VALID45[0, 0] = False
K = np.array([[50.0, 0.0, 15.5], [0.0, 50.0, 11.5], [0.0, 0.0, 1.0]])
POSE = np.eye(4)
POSE[:3, 3] = [0.1, -0.2, 0.3]
DEPTH = 2.0 + 0.1 * _rng.random((24, 32))
UV = np.array([[3.0, 4.0], [10.5, 7.0], [20.0, 15.0], [30.0, 2.0], [1.0, 22.0]])
IMAGE_U8 = (_rng.random((6, 8, 3)) * 255).astype(np.uint8)
for _a in (PTS, SRC, SDF, WEIGHTS, NORMALS3, PMAP, VALID45, K, POSE, DEPTH, UV, IMAGE_U8):
    _a.flags.writeable = False


def planes3() -> Plane[Any]:
    """Three distinct planes (batch ``(3,)``)."""
    return Plane(NORMALS3, [0.5, -1.0, 2.0])


def plane1() -> Plane[Any]:
    """One plane (batch ``()``)."""
    return Plane([0.2, 0.1, 1.0], -0.5)


def rotation() -> np.ndarray:
    """A proper rotation (30° about z)."""
    c, s = np.cos(np.pi / 6), np.sin(np.pi / 6)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


_TMP: list[Path] = []


def tmp_dir() -> Path:
    """A fresh folder under one session temp root (removed at interpreter exit)."""
    if not _TMP:
        import atexit

        _TMP.append(Path(tempfile.mkdtemp(prefix="symplane-fuzz-")))
        atexit.register(shutil.rmtree, _TMP[0], ignore_errors=True)
    return Path(tempfile.mkdtemp(dir=_TMP[0]))


# ============================================================================ symplane (core)


@entry("Plane", "symplane.Plane", "normal offset", torch=True)
def _() -> dict[str, Any]:
    return {"normal": NORMALS3, "offset": np.array([0.5, -1.0, 2.0])}


@entry("Plane.from_unit", "symplane.Plane.from_unit", "normal offset validate:bool", torch=True)
def _() -> dict[str, Any]:
    n = NORMALS3 / np.linalg.norm(NORMALS3, axis=-1, keepdims=True)
    return {"normal": n, "offset": np.array([0.5, -1.0, 2.0]), "validate": True}


@entry("Plane.from_point_normal", "symplane.Plane.from_point_normal", "point normal", torch=True)
def _() -> dict[str, Any]:
    return {"point": PTS[:3], "normal": NORMALS3}


@entry("Plane.from_equation", "symplane.Plane.from_equation", "equation", torch=True)
def _() -> dict[str, Any]:
    return {"equation": np.array([[0.0, 3.0, 4.0, 10.0], [1.0, 0.5, 0.0, -2.0]])}


for _m in ("signed_distance", "project", "reflect"):
    entry(f"Plane.{_m}", f"symplane.Plane.{_m}", "points", torch=True)(
        lambda: {"self": plane1(), "points": PTS}
    )


@entry("Plane.canonical", "symplane.Plane.canonical", "reference", torch=True)
def _() -> dict[str, Any]:
    return {"self": planes3(), "reference": np.array([0.0, 0.3, 1.0])}


@entry(
    "Plane.oriented_toward",
    "symplane.Plane.oriented_toward",
    "point atol:float tie_direction",
    torch=True,
)
def _() -> dict[str, Any]:
    return {
        "self": planes3(),
        "point": np.array([0.1, 0.2, 0.3]),
        "atol": 1e-9,
        "tie_direction": np.array([1.0, 0.0, 0.0]),
    }


@entry("Plane.transform", "symplane.Plane.transform", "rotation translation scale", torch=True)
def _() -> dict[str, Any]:
    return {
        "self": planes3(),
        "rotation": rotation(),
        "translation": np.array([0.5, -1.0, 2.0]),
        "scale": np.array([2.0, 1.0, 0.5]),
    }


for _m in ("angle_to", "offset_difference"):
    entry(f"Plane.{_m}", f"symplane.Plane.{_m}", "other:plane", torch=True)(
        lambda: {"self": planes3(), "other": Plane(NORMALS3[::-1], [1.0, 0.0, -1.0])}
    )


@entry(
    "Plane.isclose",
    "symplane.Plane.isclose",
    "other:plane angle_tol_deg:float offset_tol:float",
    torch=True,
)
def _() -> dict[str, Any]:
    return {
        "self": planes3(),
        "other": Plane(NORMALS3[::-1], [1.0, 0.0, -1.0]),
        "angle_tol_deg": 1.0,
        "offset_tol": 1e-3,
    }


@entry(
    "Plane.reshape",
    "symplane.Plane.reshape",
    "shape:size",
    call=lambda self, shape: self.reshape(shape),
)
def _() -> dict[str, Any]:
    return {"self": Plane(np.eye(3)[[0, 1, 2, 0]], np.zeros(4)), "shape": (2, 2)}


@entry("Plane.stack", "symplane.Plane.stack", "planes:seq/plane axis:int", torch=True)
def _() -> dict[str, Any]:
    return {"planes": [planes3(), planes3().flipped()], "axis": 0}


@entry("Plane.concatenate", "symplane.Plane.concatenate", "planes:seq/plane axis:int", torch=True)
def _() -> dict[str, Any]:
    return {"planes": [planes3(), Plane(NORMALS3[:2], [0.1, 0.2])], "axis": 0}


def _enter_value_checks(enabled: Any) -> bool:
    """Enter and leave the block: the switch's effect, not just its construction, is fuzzed."""
    from symplane.options import value_checks, value_checks_enabled

    with value_checks(enabled):
        return value_checks_enabled()


@entry(
    "options.value_checks",
    "symplane.options.value_checks",
    "enabled:bool",
    call=_enter_value_checks,
)
def _() -> dict[str, Any]:
    return {"enabled": False}


@entry("Plane.to", "symplane.Plane.to", "device:device dtype:dtype")
def _() -> dict[str, Any]:
    return {"self": planes3(), "device": None, "dtype": np.float32}


@entry(
    "Plane.as_torch", "symplane.Plane.as_torch", "device:device dtype:dtype", requires=("torch",)
)
def _() -> dict[str, Any]:
    return {"self": planes3(), "device": "cpu", "dtype": None}


def _similarity() -> Similarity[Any]:
    return Similarity(np.array([2.0, 0.5]), np.stack([rotation(), np.eye(3)]), PTS[:2])


@entry("Similarity", "symplane.Similarity", "scale rotation translation", torch=True)
def _() -> dict[str, Any]:
    return {
        "scale": np.array([2.0, 0.5]),
        "rotation": np.stack([rotation(), np.eye(3)]),
        "translation": PTS[:2],
    }


@entry("Similarity.apply", "symplane.Similarity.apply", "points", torch=True)
def _() -> dict[str, Any]:
    return {"self": _similarity(), "points": np.stack([PTS, SRC])}


@entry("Similarity.apply_to_plane", "symplane.Similarity.apply_to_plane", "plane:plane", torch=True)
def _() -> dict[str, Any]:
    return {"self": _similarity(), "plane": Plane(NORMALS3[:2], [0.5, -1.0])}


@entry(
    "align_similarity",
    "symplane.align_similarity",
    "src dst weights estimate_scale:bool rtol:float",
    torch=True,
)
def _() -> dict[str, Any]:
    dst = 1.5 * PTS @ rotation().T + [1.0, 2.0, 3.0]
    return {"src": PTS, "dst": dst, "weights": WEIGHTS, "estimate_scale": True, "rtol": 1e-10}


def _candidates() -> Plane[Any]:
    gen = np.random.default_rng(1)
    normals = np.repeat(np.eye(3), 4, axis=0) + 0.005 * gen.normal(size=(12, 3))
    return Plane(normals, np.repeat([1.0, 2.0, 3.0], 4))


@entry(
    "cluster_planes",
    "symplane.cluster_planes",
    "planes:plane angle_eps_deg:float offset_eps:float min_samples:int scale:float weights "
    "algorithm:str",
    torch=True,
)
def _() -> dict[str, Any]:
    return {
        "planes": _candidates(),
        "angle_eps_deg": 3.0,
        "offset_eps": 0.1,
        "min_samples": 2,
        "scale": None,
        "weights": WEIGHTS,
        "algorithm": "graph",
    }


def _dihedral_planes() -> Plane[Any]:
    ang = np.radians([0.0, 22.5, 45.0, 90.0, 112.5])
    return Plane(np.stack([np.cos(ang), np.sin(ang), 0 * ang], 1), 0.0)


@entry(
    "complete_dihedral",
    "symplane.complete_dihedral",
    "planes:plane angle_tol_deg:float distance_tol:float max_order:int min_members:int",
    torch=True,
)
def _() -> dict[str, Any]:
    return {
        "planes": _dihedral_planes(),
        "angle_tol_deg": 1.0,
        "distance_tol": None,
        "max_order": 24,
        "min_members": 3,
    }


@entry("fit_plane", "symplane.fit_plane", "points weights rtol:float", torch=True)
def _() -> dict[str, Any]:
    return {"points": PTS, "weights": WEIGHTS, "rtol": 1e-6}


@entry("fit_plane_to_sdf", "symplane.fit_plane_to_sdf", "points sdf weights rtol:float", torch=True)
def _() -> dict[str, Any]:
    return {"points": PTS, "sdf": SDF, "weights": WEIGHTS, "rtol": 1e-6}


@entry("fit_reflection", "symplane.fit_reflection", "src dst weights rtol:float", torch=True)
def _() -> dict[str, Any]:
    return {"src": SRC, "dst": PTS, "weights": WEIGHTS, "rtol": 1e-10}


@entry(
    "fit_reflection_ransac",
    "symplane.fit_reflection_ransac",
    "src dst threshold:float rng:seed max_trials:int confidence:float sample_size:int "
    "min_inliers:int refine_iterations:int",
    torch=True,
)
def _() -> dict[str, Any]:
    return {
        "src": SRC,
        "dst": PTS,
        "threshold": 0.05,
        "rng": 0,
        "max_trials": 50,
        "confidence": 0.999,
        "sample_size": 1,
        "min_inliers": 3,
        "refine_iterations": 2,
    }


@entry(
    "match_planes",
    "symplane.match_planes",
    "pred:plane gt:plane cost:str points rho:str",
    torch=True,
)
def _() -> dict[str, Any]:
    return {
        "pred": planes3(),
        "gt": Plane(NORMALS3[:2], [0.4, -1.1]),
        "cost": "dense",
        "points": PTS,
        "rho": "max_distance",
    }


@entry("plane_from_reflection", "symplane.plane_from_reflection", "matrix atol:float", torch=True)
def _() -> dict[str, Any]:
    return {"matrix": sp.reflection_matrix(planes3()), "atol": None}


@entry(
    "random_planes",
    "symplane.random_planes",
    "size:size offset_scale:float rng:seed dtype:dtype device:device",
)
def _() -> dict[str, Any]:
    return {"size": (2, 3), "offset_scale": 1.0, "rng": 0, "dtype": None, "device": None}


@entry("reflect", "symplane.reflect", "points plane:plane", torch=True)
def _() -> dict[str, Any]:
    return {"points": np.stack([PTS, SRC, PTS]), "plane": planes3()}


@entry("reflection_matrix", "symplane.reflection_matrix", "plane:plane", torch=True)
def _() -> dict[str, Any]:
    return {"plane": planes3()}


@entry(
    "reflection_objective",
    "symplane.reflection_objective",
    "src dst plane:plane weights",
    torch=True,
)
def _() -> dict[str, Any]:
    return {"src": SRC, "dst": PTS, "plane": MIRROR, "weights": WEIGHTS}


@entry(
    "rotation_axes",
    "symplane.rotation_axes",
    "planes:plane parallel_tol_deg:float",
    torch=True,
)
def _() -> dict[str, Any]:
    return {"planes": planes3(), "parallel_tol_deg": 1e-6}


@entry("sdf_map", "symplane.sdf_map", "point_map plane:plane valid fill_value:float", torch=True)
def _() -> dict[str, Any]:
    return {
        "point_map": PMAP,
        "plane": Plane(NORMALS3[:2], [0.5, -1.0]).reshape(2, 1),
        "valid": VALID45,
        "fill_value": 0.0,
    }


@entry("sdf_objective", "symplane.sdf_objective", "points sdf plane:plane weights", torch=True)
def _() -> dict[str, Any]:
    return {"points": PTS, "sdf": SDF, "plane": MIRROR, "weights": WEIGHTS}


@entry(
    "sdf_targets",
    "symplane.sdf_targets",
    "pred_points gt_points gt_planes:plane valid orientation:str camera_center",
    torch=True,
)
def _() -> dict[str, Any]:
    return {
        "pred_points": 0.5 * PMAP @ rotation().T + 1.0,
        "gt_points": PMAP,
        "gt_planes": Plane(NORMALS3[:2], [0.5, -1.0]),
        "valid": VALID45,
        "orientation": "camera",
        "camera_center": np.array([0.0, 0.0, -1.0]),
    }


_VIS = "planes:plane depth intrinsics cam_from_world valid crop:float"


def _vis_depth() -> dict[str, Any]:
    return {
        "planes": Plane([[1.0, 0.0, 0.0], [0.0, 1.0, 0.1]], [0.0, -0.05]),
        "depth": DEPTH,
        "intrinsics": K,
        "cam_from_world": POSE,
        "valid": DEPTH > 2.01,
        "crop": 0.8,
    }


def _vis_points() -> dict[str, Any]:
    pm = np.zeros((12, 12, 3))
    pm[..., 0] = np.linspace(-1.0, 1.0, 12)[None, :]
    pm[..., 1] = np.linspace(-1.0, 1.0, 12)[:, None]
    pm[..., 2] = 2.0
    return {
        "planes": Plane([[1.0, 0.0, 0.0], [0.0, 1.0, 0.1]], [0.0, -0.05]),
        "point_map": pm,
        "valid": np.ones((12, 12), bool),
        "crop": 0.8,
    }


_VIS_OPTS = " min_pixels:int min_fraction:float"
entry("visible_planes", "symplane.visible_planes", _VIS + _VIS_OPTS, torch=True)(
    lambda: {**_vis_depth(), "min_pixels": 10, "min_fraction": 0.05}
)
entry(
    "visible_planes@point_map",
    "symplane.visible_planes",
    "planes:plane point_map valid crop:float" + _VIS_OPTS,
    torch=True,
)(lambda: {**_vis_points(), "min_pixels": 10, "min_fraction": 0.05})
entry("visibility.plane_side_counts", "symplane.visibility.plane_side_counts", _VIS, torch=True)(
    _vis_depth
)
entry(
    "visibility.plane_side_counts@point_map",
    "symplane.visibility.plane_side_counts",
    "planes:plane point_map valid crop:float",
    torch=True,
)(_vis_points)


# ============================================================================ matching, cluster


@entry("matching.angle_matrix", "symplane.matching.angle_matrix", "pred:plane gt:plane", torch=True)
def _() -> dict[str, Any]:
    return {"pred": planes3(), "gt": Plane(NORMALS3[:2], [0.4, -1.1])}


@entry(
    "matching.dense_error_matrix",
    "symplane.matching.dense_error_matrix",
    "pred:plane gt:plane points rho:str",
    torch=True,
    nan_ok=("result",),  # documented: NaN everywhere when `points` is empty
)
def _() -> dict[str, Any]:
    return {
        "pred": planes3(),
        "gt": Plane(NORMALS3[:2], [0.4, -1.1]),
        "points": PTS,
        "rho": "max_distance",
    }


@entry("cluster.default_scale", "symplane.cluster.default_scale", "offsets", torch=True)
def _() -> dict[str, Any]:
    return {"offsets": np.array([1.0, -2.0, 3.0, 0.5])}


# ============================================================================ camera

_CAM = "symplane.camera."


@entry("camera.camera_center", _CAM + "camera_center", "cam_from_world")
def _() -> dict[str, Any]:
    return {"cam_from_world": POSE}


@entry("camera.invert_pose", _CAM + "invert_pose", "cam_from_world")
def _() -> dict[str, Any]:
    return {"cam_from_world": POSE}


for _f in ("colmap_to_opencv_pixels", "opencv_to_colmap_pixels"):
    entry(f"camera.{_f}", _CAM + _f, "uv")(lambda: {"uv": UV})


@entry("camera.flip_camera", _CAM + "flip_camera", "K cam_from_world width:int")
def _() -> dict[str, Any]:
    return {"K": K, "cam_from_world": POSE, "width": 32}


@entry("camera.flip_image", _CAM + "flip_image", "image")
def _() -> dict[str, Any]:
    return {"image": IMAGE_U8}


@entry("camera.flip_intrinsics", _CAM + "flip_intrinsics", "K width:int")
def _() -> dict[str, Any]:
    return {"K": K, "width": 32}


@entry("camera.flip_pixels", _CAM + "flip_pixels", "uv width:int convention:str")
def _() -> dict[str, Any]:
    return {"uv": UV, "width": 32, "convention": "opencv"}


@entry(
    "camera.intrinsics_matrix",
    _CAM + "intrinsics_matrix",
    "fx:float fy:float cx:float cy:float skew:float",
)
def _() -> dict[str, Any]:
    return {"fx": 50.0, "fy": 55.0, "cx": 15.5, "cy": 11.5, "skew": 0.0}


@entry(
    "camera.plane_extent",
    _CAM + "plane_extent",
    "plane:plane points band:float quantiles:tuple",
)
def _() -> dict[str, Any]:
    pts = np.array([[0.0, y, z] for y in (-1, 1) for z in (0, 2)] + [[5.0, 0, 0], [0.01, 0, 1]])
    return {"plane": Plane([1.0, 0, 0], 0.0), "points": pts, "band": 0.1, "quantiles": (0.0, 1.0)}


@entry("camera.project_plane", _CAM + "project_plane", "polygon K cam_from_world near:float")
def _() -> dict[str, Any]:
    quad = np.array([[-1.0, -1, 4], [1, -1, 4], [1, 1, 4], [-1, 1, 4]])
    return {"polygon": quad, "K": K, "cam_from_world": POSE, "near": 1e-3}


@entry("camera.project_points", _CAM + "project_points", "points K cam_from_world")
def _() -> dict[str, Any]:
    return {"points": PTS, "K": K, "cam_from_world": POSE}


@entry("camera.scale_intrinsics", _CAM + "scale_intrinsics", "K factor:float")
def _() -> dict[str, Any]:
    return {"K": K, "factor": 0.5}


@entry("camera.scale_intrinsics@pair", _CAM + "scale_intrinsics", "K factor:tuple")
def _() -> dict[str, Any]:
    return {"K": K, "factor": (0.5, 0.25)}


@entry("camera.unproject_depth", _CAM + "unproject_depth", "depth K cam_from_world valid")
def _() -> dict[str, Any]:
    return {"depth": DEPTH[:4, :5], "K": K, "cam_from_world": POSE, "valid": VALID45}


@entry("camera.unproject_pixels", _CAM + "unproject_pixels", "uv depth K cam_from_world")
def _() -> dict[str, Any]:
    return {"uv": UV, "depth": np.array([2.0, 1.5, 3.0, 2.5, 1.0]), "K": K, "cam_from_world": POSE}


# ============================================================================ metrics

_MET = "symplane.metrics."
# DistanceRecord fields are NaN when undefined (no prediction, no (visible) GT): documented in
# symplane.metrics.DistanceRecord and geodesic_distance.
_RECORD_NAN = ("result/exactness", "result/completeness", "result/value")
_IMAGE_NAN = ("result/geodesic/*", "result/dense/*", "result/*/geodesic/*", "result/*/dense/*")
_OPTS_F = " mode:str strict:bool empty_fscore:float matching:str"


@entry(
    "metrics.dense_symmetry_error",
    _MET + "dense_symmetry_error",
    "pred_planes:plane gt_planes:plane points visible rho:str mode:str",
    nan_ok=_RECORD_NAN,
)
def _() -> dict[str, Any]:
    return {
        "pred_planes": planes3(),
        "gt_planes": Plane(NORMALS3[:2], [0.4, -1.1]),
        "points": PTS,
        "visible": np.array([True, False]),
        "rho": "max_distance",
        "mode": "archsym",
    }


@entry(
    "metrics.evaluate",
    _MET + "evaluate",
    "pred:plane gt:plane visible points scene:str image:str thresholds_deg:tuple rho:str"
    + _OPTS_F
    + " duplicate_tol:tuple",
    nan_ok=_IMAGE_NAN,
)
def _() -> dict[str, Any]:
    return {
        "pred": planes3(),
        "gt": Plane(NORMALS3[:2], [0.4, -1.1]),
        "visible": np.array([True, True]),
        "points": PTS,
        "scene": "s",
        "image": "a",
        "thresholds_deg": (1.0, 5.0, 15.0),
        "rho": "max_distance",
        "mode": "archsym",
        "strict": True,
        "empty_fscore": 1.0,
        "matching": "hungarian",
        "duplicate_tol": (5.0, 0.02),
    }


@entry(
    "metrics.evaluate_batch",
    _MET + "evaluate_batch",
    "pred gt visible pred_mask gt_mask scenes:tuple images:tuple thresholds_deg:tuple" + _OPTS_F,
    nan_ok=_IMAGE_NAN,
)
def _() -> dict[str, Any]:
    pred = np.array([[[1.0, 0, 0], [0, 0, 1.0]], [[0, 1.0, 0], [0, 0.1, 1.0]]])
    gt = np.array([[[1.0, 0, 0]], [[0, 1.0, 0.05]]])
    return {
        "pred": pred,
        "gt": gt,
        "visible": np.array([[True], [True]]),
        "pred_mask": np.array([[True, False], [True, True]]),
        "gt_mask": np.array([[True], [True]]),
        "scenes": ("s", "t"),
        "images": ("a", "b"),
        "thresholds_deg": (5.0,),
        "mode": "archsym",
        "strict": True,
        "empty_fscore": 1.0,
        "matching": "hungarian",
    }


for _f in ("f_score", "f_score_counts"):
    entry(
        f"metrics.{_f}",
        _MET + _f,
        "pred gt visible threshold_deg:float" + _OPTS_F,
    )(
        lambda: {
            "pred": np.array([[1.0, 0, 0], [1.0, 0.01, 0]]),
            "gt": np.array([[1.0, 0, 0], [0, 1.0, 0]]),
            "visible": np.array([True, True]),
            "threshold_deg": 5.0,
            "mode": "archsym",
            "strict": True,
            "empty_fscore": 1.0,
            "matching": "hungarian",
        }
    )


@entry(
    "metrics.geodesic_distance",
    _MET + "geodesic_distance",
    "pred_normals gt_normals visible mode:str",
    nan_ok=_RECORD_NAN,
)
def _() -> dict[str, Any]:
    return {
        "pred_normals": NORMALS3,
        "gt_normals": NORMALS3[:2] + 0.01,
        "visible": np.array([True, False]),
        "mode": "archsym",
    }


def _records() -> list[Any]:
    from symplane.metrics import evaluate

    x, y = [1.0, 0, 0], [0, 1.0, 0]
    return [
        evaluate([x], [x, y], scene="s", thresholds_deg=[5.0]),
        evaluate([y], [x], scene="t", thresholds_deg=[5.0]),
    ]


# summarize: a scene whose images all lack ground truth has NaN geodesic/dense values and the
# overall row of an empty set is NaN (documented in symplane.metrics.summarize).
_SUMMARY_NAN = (
    "result/*/geodesic/*",
    "result/*/*/geodesic/*",
    "result/*/dense/*",
    "result/*/*/dense/*",
    "result/*/fscore",
    "result/*/*/fscore",
    # what F hides: precision is NaN without predictions, recall without GT, counts of no images
    "result/*/precision",
    "result/*/*/precision",
    "result/*/recall",
    "result/*/*/recall",
    "result/*/planes_per_image",
    "result/*/gt_per_image",
    "result/*/visible_gt_per_image",
)


@entry(
    "metrics.summarize",
    _MET + "summarize",
    "records:seq/object median:str",
    nan_ok=_SUMMARY_NAN,
)
def _() -> dict[str, Any]:
    return {"records": _records(), "median": "numpy"}


@entry("metrics.table1_markdown", _MET + "table1_markdown", "summaries:mapping")
def _() -> dict[str, Any]:
    from symplane.metrics import summarize

    s = summarize(_records())
    return {"summaries": {"ours": s, "copy": s}}


@entry("metrics.Summary.to_markdown", _MET + "Summary.to_markdown", "method:str")
def _() -> dict[str, Any]:
    from symplane.metrics import summarize

    return {"self": summarize(_records()), "method": "ours"}


# ============================================================================ augment

_AUG = "symplane.augment."


def _sample_fields() -> dict[str, Any]:
    gen = np.random.default_rng(2)
    pts = gen.normal(size=(10, 12, 3)) + np.array([0.0, 0.0, 3.0])
    return {
        "image": gen.random((10, 12, 3)),
        "points": pts,
        "valid": np.ones((10, 12), bool),
        "planes": Plane([[1.0, 0, 0], [0, 1.0, 0.2]], [0.1, -0.3]),
        "visible": np.array([True, False]),
        "K": np.array([[10.0, 0, 5.5], [0, 10.0, 4.5], [0, 0, 1]]),
    }


@functools.cache
def _sample() -> Any:
    from symplane.augment import DetectionSample

    return DetectionSample(**_sample_fields())


@entry(
    "augment.DetectionSample",
    _AUG + "DetectionSample",
    "image points valid planes:plane visible K",
    torch=True,
)
def _() -> dict[str, Any]:
    return _sample_fields()


@entry(
    "augment.augment",
    _AUG + "augment",
    "sample:object rng:seed flip_probability:float crop_min_fraction:float jitter:tuple size:size",
)
def _() -> dict[str, Any]:
    return {
        "sample": _sample(),
        "rng": 0,
        "flip_probability": 0.5,
        "crop_min_fraction": 0.8,
        "jitter": (0.2, 0.2, 0.2),
        "size": (8, 6),
    }


@entry("augment.center_crop", _AUG + "center_crop", "sample:object fraction:float")
def _() -> dict[str, Any]:
    return {"sample": _sample(), "fraction": 0.8}


@entry("augment.center_crop@pair", _AUG + "center_crop", "sample:object fraction:tuple")
def _() -> dict[str, Any]:
    return {"sample": _sample(), "fraction": (0.8, 0.5)}


@entry(
    "augment.color_jitter",
    _AUG + "color_jitter",
    "sample:object rng:seed brightness:float contrast:float saturation:float",
)
def _() -> dict[str, Any]:
    return {"sample": _sample(), "rng": 0, "brightness": 0.2, "contrast": 0.2, "saturation": 0.2}


for _f in ("hflip", "normalize_scale"):
    entry(f"augment.{_f}", _AUG + _f, "sample:object")(lambda: {"sample": _sample()})


@entry(
    "augment.random_center_crop",
    _AUG + "random_center_crop",
    "sample:object rng:seed min_fraction:float",
)
def _() -> dict[str, Any]:
    return {"sample": _sample(), "rng": 0, "min_fraction": 0.8}


@entry("augment.resize", _AUG + "resize", "sample:object size:size")
def _() -> dict[str, Any]:
    return {"sample": _sample(), "size": (5, 7)}


# ============================================================================ viz


@entry("viz.plane_basis", "symplane.viz.plane_basis", "plane:plane", torch=True)
def _() -> dict[str, Any]:
    return {"plane": planes3()}


@entry("viz.plane_quad", "symplane.viz.plane_quad", "plane:plane center size:float", torch=True)
def _() -> dict[str, Any]:
    return {"plane": planes3(), "center": np.array([0.0, 0.5, 1.0]), "size": 2.0}


@functools.cache
def _axis() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.figure().add_subplot(projection="3d")


def _plot_args() -> dict[str, Any]:
    ax = _axis()
    for artist in list(ax.collections) + list(ax.texts):
        artist.remove()  # keep the shared axis small from call to call
    return {
        "ax": ax,
        "planes": Plane([[1.0, 0, 0], [0, 1.0, 0]], [0.0, 0.5]),
        "center": np.array([0.0, 0.0, 0.0]),
        "size": 2.0,
        "colors": ("red", "blue"),
        "alpha": 0.3,
        "labels": ("a", "b"),
    }


entry(
    "viz.plot_planes_3d",
    "symplane.viz.plot_planes_3d",
    "ax:object planes:plane center size:float colors:tuple alpha:float labels:tuple",
    requires=("matplotlib",),
)(_plot_args)


# ============================================================================ synthetic

_SYN = "symplane.synthetic."


@functools.cache
def _scene() -> Any:
    from symplane.synthetic import make_scene

    return make_scene("hall", seed=0)


@functools.cache
def _views() -> tuple[Any, ...]:
    from symplane.synthetic import render_views

    return tuple(render_views(_scene(), 2, size=(24, 32), seed=0))


@functools.cache
def _saved_scene() -> Path:
    from symplane.synthetic import save_scene

    return save_scene(tmp_dir() / "hall", _scene(), list(_views()))


_SYNTH = ("trimesh",)


@entry("camera.Camera", _CAM + "Camera", "K cam_from_world height:int width:int")
def _() -> dict[str, Any]:
    return {"K": K, "cam_from_world": POSE, "height": 24, "width": 32}


def _camera() -> Any:
    from symplane.camera import Camera

    return Camera(K, POSE, 24, 32)


@entry("camera.Camera.project", _CAM + "Camera.project", "points")
def _() -> dict[str, Any]:
    return {"self": _camera(), "points": PTS}


@entry("camera.Camera.unproject", _CAM + "Camera.unproject", "depth valid")
def _() -> dict[str, Any]:
    return {"self": _camera(), "depth": DEPTH, "valid": DEPTH > 2.01}


@entry("camera.Camera.unproject_cam", _CAM + "Camera.unproject_cam", "depth")
def _() -> dict[str, Any]:
    return {"self": _camera(), "depth": DEPTH}


@entry("camera.Camera.resized", _CAM + "Camera.resized", "height:int width:int")
def _() -> dict[str, Any]:
    return {"self": _camera(), "height": 12, "width": 16}


@entry("synthetic.ViewDataset", _SYN + "ViewDataset", "root:path", requires=_SYNTH)
def _() -> dict[str, Any]:
    return {"root": _saved_scene()}


@entry("synthetic.fold_points", _SYN + "fold_points", "points group")
def _() -> dict[str, Any]:
    from symplane.synthetic import symmetry_group

    return {"points": PTS, "group": symmetry_group([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])}


@entry("synthetic.symmetry_group", _SYN + "symmetry_group", "normals")
def _() -> dict[str, Any]:
    return {"normals": np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])}


@entry("synthetic.load_scene", _SYN + "load_scene", "path:path", requires=_SYNTH)
def _() -> dict[str, Any]:
    return {"path": _saved_scene()}


@entry("synthetic.make_scene", _SYN + "make_scene", "kind:str seed:seed", requires=_SYNTH)
def _() -> dict[str, Any]:
    return {"kind": "hall", "seed": 1}


@entry(
    "synthetic.plane_polygons",
    _SYN + "plane_polygons",
    "view:object scene:object near:float",
    requires=_SYNTH,
)
def _() -> dict[str, Any]:
    return {"view": _views()[0], "scene": _scene(), "near": 1e-3}


@functools.cache
def _png() -> Path:
    from symplane.synthetic import write_png

    path = tmp_dir() / "a.png"
    write_png(path, IMAGE_U8)
    return path


@entry("synthetic.read_png", _SYN + "read_png", "path:path")
def _() -> dict[str, Any]:
    return {"path": _png()}


@entry("synthetic.write_png", _SYN + "write_png", "path:path image")
def _() -> dict[str, Any]:
    return {"path": tmp_dir() / "w.png", "image": IMAGE_U8}


_RENDER = "lighting:str backend:str antialias:int crop:float min_pixels:int min_side_fraction:float"


@entry(
    "synthetic.render_view",
    _SYN + "render_view",
    "scene:object camera:object name:str " + _RENDER,
    requires=_SYNTH,
)
def _() -> dict[str, Any]:
    from symplane.synthetic import sample_cameras

    cam = sample_cameras(_scene(), 1, size=(12, 16), seed=0)[0]
    return {
        "scene": _scene(),
        "camera": cam,
        "name": "v",
        "lighting": "symmetric",
        "backend": "auto",
        "antialias": 1,
        "crop": 0.8,
        "min_pixels": None,
        "min_side_fraction": 0.05,
    }


@entry(
    "synthetic.render_views",
    _SYN + "render_views",
    "scene:object n_views:int size:size seed:seed variety:str " + _RENDER,
    requires=_SYNTH,
)
def _() -> dict[str, Any]:
    return {
        "scene": _scene(),
        "n_views": 1,
        "size": (12, 16),
        "seed": 0,
        "variety": "standard",
        "lighting": "symmetric",
        "backend": "auto",
        "antialias": 1,
        "crop": 0.8,
        "min_pixels": None,
        "min_side_fraction": 0.05,
    }


@entry(
    "synthetic.sample_cameras",
    _SYN + "sample_cameras",
    "scene:object n_views:int size:size seed:seed backend:str variety:str",
    requires=_SYNTH,
)
def _() -> dict[str, Any]:
    return {
        "scene": _scene(),
        "n_views": 2,
        "size": (12, 16),
        "seed": 0,
        "backend": "auto",
        "variety": "standard",
    }


@entry(
    "synthetic.save_scene",
    _SYN + "save_scene",
    "path:path scene:object views:seq/object visibility:mapping overwrite:bool",
    requires=_SYNTH,
)
def _() -> dict[str, Any]:
    return {
        "path": tmp_dir() / "s",
        "scene": _scene(),
        "views": list(_views()),
        "visibility": {"min_pixels": 10},
        "overwrite": False,
    }


# ============================================================================ annotate

_ANN = "symplane.annotate."
_CV = ("cv2",)


def _textured(h: int, w: int, seed: int) -> np.ndarray:
    import cv2

    gen = np.random.default_rng(seed)
    img = (gen.random((h, w, 3)) * 255).astype(np.uint8)
    return np.ascontiguousarray(cv2.GaussianBlur(img, (5, 5), 0))


@functools.cache
def _scene_images() -> Any:
    from symplane.annotate import scene_from_views

    return scene_from_views(list(_views()))


@functools.cache
def _annotated() -> tuple[Any, Any]:
    """A scene whose annotation has at least one plane (the docstring example's setup)."""
    from symplane.annotate import annotate_scene, scene_from_views
    from symplane.synthetic import make_scene, render_views

    views = render_views(make_scene("facade", seed=0), 4, size=(240, 320), seed=0)
    scene = scene_from_views(views)
    return scene, annotate_scene(scene, executor="serial")


def _frame_fields() -> dict[str, Any]:
    from symplane.annotate import SparseGeometry

    gen = np.random.default_rng(3)
    sparse = SparseGeometry(UV, gen.normal(size=(5, 3)) + np.array([0.0, 0.0, 3.0]), np.arange(5))
    return {
        "name": "a",
        "K": K,
        "cam_from_world": POSE,
        "width": 32,
        "height": 24,
        "image": (gen.random((24, 32, 3)) * 255).astype(np.uint8),
        "depth": DEPTH,
        "valid": DEPTH > 2.01,
        "sparse": sparse,
    }


@functools.cache
def _frame() -> Any:
    from symplane.annotate import Frame

    return Frame(**_frame_fields())


@entry(
    "annotate.CandidateSettings",
    _ANN + "CandidateSettings",
    "threshold:float min_inliers:int min_inlier_ratio:float sparse_radius:float max_trials:int",
)
def _() -> dict[str, Any]:
    return {
        "threshold": 0.02,
        "min_inliers": 12,
        "min_inlier_ratio": 0.15,
        "sparse_radius": 3.0,
        "max_trials": 1000,
    }


@entry("annotate.Features", _ANN + "Features", "uv descriptors size:size")
def _() -> dict[str, Any]:
    return {"uv": UV, "descriptors": np.ones((5, 8), np.float32), "size": (24, 32)}


@entry(
    "annotate.Frame",
    _ANN + "Frame",
    "name:str K cam_from_world width:int height:int image depth valid sparse:object",
)
def _() -> dict[str, Any]:
    return _frame_fields()


@entry("annotate.ImagePair", _ANN + "ImagePair", "query:int flipped:int")
def _() -> dict[str, Any]:
    return {"query": 0, "flipped": 1}


@entry("annotate.Matches", _ANN + "Matches", "uv_a uv_b scores n_candidates:int")
def _() -> dict[str, Any]:
    return {"uv_a": UV, "uv_b": UV[::-1], "scores": np.linspace(0.1, 0.9, 5), "n_candidates": 9}


@entry("annotate.Matches.empty", _ANN + "Matches.empty", "n_candidates:int")
def _() -> dict[str, Any]:
    return {"n_candidates": 3}


@entry(
    "annotate.SceneImages",
    _ANN + "SceneImages",
    "frames:seq/object points colors source:str reference_planes:plane metadata:mapping",
)
def _() -> dict[str, Any]:
    return {
        "frames": [_frame()],
        "points": PTS + np.array([0.0, 0.0, 3.0]),
        "colors": np.full((12, 3), 128, np.uint8),
        "source": "arrays",
        "reference_planes": planes3(),
        "metadata": {"kind": "test"},
    }


@entry("annotate.SparseGeometry", _ANN + "SparseGeometry", "uv xyz point_ids")
def _() -> dict[str, Any]:
    return {"uv": UV, "xyz": PTS[:5], "point_ids": np.arange(5)}


@entry(
    "annotate.SiftMatcher",
    _ANN + "SiftMatcher",
    "n_features:int ratio:float max_size:int ransac_px:float min_matches:int "
    "contrast_threshold:float flann_above:int",
)
def _() -> dict[str, Any]:
    return {
        "n_features": 200,
        "ratio": 0.8,
        "max_size": 64,
        "ransac_px": 1.5,
        "min_matches": 12,
        "contrast_threshold": 0.02,
        "flann_above": 3000,
    }


def _matcher() -> Any:
    from symplane.annotate import SiftMatcher

    return SiftMatcher(n_features=200, max_size=64)


@entry("annotate.SiftMatcher.extract", _ANN + "SiftMatcher.extract", "image", requires=_CV)
def _() -> dict[str, Any]:
    return {"self": _matcher(), "image": _textured(48, 64, 0)}


@entry(
    "annotate.SiftMatcher.match",
    _ANN + "SiftMatcher.match",
    "image_a image_b",
    requires=_CV,
)
def _() -> dict[str, Any]:
    img = _textured(48, 64, 0)
    return {"self": _matcher(), "image_a": img, "image_b": img}


@functools.cache
def _features() -> Any:
    return _matcher().extract(_textured(48, 64, 0))


@entry(
    "annotate.SiftMatcher.match_features",
    _ANN + "SiftMatcher.match_features",
    "a:object b:object",
    requires=_CV,
)
def _() -> dict[str, Any]:
    return {"self": _matcher(), "a": _features(), "b": _features()}


@entry(
    "annotate.annotate_scene",
    _ANN + "annotate_scene",
    "scene:object matcher:object similarity:str n_neighbors:int within_view:bool "
    "pairs:seq/object settings:object angle_eps_deg:float offset_eps:float min_pairs:int "
    "min_support:float dihedral:bool executor:str n_workers:int seed:seed progress:bool",
    requires=(*_SYNTH, *_CV),
    nan_ok=("result/candidates/*/rms",),
    timeout=10.0,
)
def _() -> dict[str, Any]:
    from symplane.annotate import CandidateSettings, ImagePair

    return {
        "scene": _scene_images(),
        "matcher": _matcher(),
        "similarity": "auto",
        "n_neighbors": 1,
        "within_view": True,
        "pairs": [ImagePair(0, 0), ImagePair(0, 1)],
        "settings": CandidateSettings(max_trials=50),
        "angle_eps_deg": 2.0,
        "offset_eps": 0.02,
        "min_pairs": 2,
        "min_support": None,
        "dihedral": False,
        "executor": "serial",
        "n_workers": None,
        "seed": 0,
        "progress": False,
    }


# A rejected pair has no fit: its rms is NaN (PairCandidate.rms defaults to nan, documented).
_CAND_NAN = ("result/*/rms", "result/candidates/*/rms")


@entry(
    "annotate.candidate_planes",
    _ANN + "candidate_planes",
    "scene:object pairs:seq/object matcher:object settings:object scale:float executor:str "
    "n_workers:int seed:seed progress:bool",
    requires=(*_SYNTH, *_CV),
    nan_ok=_CAND_NAN,
    timeout=10.0,
)
def _() -> dict[str, Any]:
    from symplane.annotate import CandidateSettings, ImagePair

    return {
        "scene": _scene_images(),
        "pairs": [ImagePair(0, 0), ImagePair(0, 1)],
        "matcher": _matcher(),
        "settings": CandidateSettings(max_trials=50),
        "scale": None,
        "executor": "serial",
        "n_workers": None,
        "seed": 0,
        "progress": False,
    }


def _sparse_scene() -> Any:
    from symplane.annotate import Frame, SceneImages, SparseGeometry

    def frame(name: str, ids: list[int]) -> Any:
        g = SparseGeometry(np.zeros((len(ids), 2)), np.zeros((len(ids), 3)), np.array(ids))
        return Frame(name, np.eye(3), np.eye(4), 9, 9, sparse=g)

    return SceneImages(
        [frame("a", [1, 2, 3]), frame("b", [2, 3]), frame("c", [9])], np.zeros((0, 3))
    )


@entry(
    "annotate.covisibility_similarity",
    _ANN + "covisibility_similarity",
    "scene:object features:seq/object flipped_features:seq/object",
)
def _() -> dict[str, Any]:
    return {"scene": _sparse_scene(), "features": (), "flipped_features": ()}


def _descriptor_args() -> dict[str, Any]:
    from symplane.annotate import Features, Frame, SceneImages

    gen = np.random.default_rng(0)
    feats = [
        Features(np.zeros((30, 2)), gen.random((30, 8)).astype(np.float32), (9, 9))
        for _ in range(2)
    ]
    scene = SceneImages(
        [Frame(str(i), np.eye(3), np.eye(4), 9, 9) for i in range(2)], np.zeros((0, 3))
    )
    return {"scene": scene, "features": feats, "flipped_features": feats[::-1]}


@entry(
    "annotate.descriptor_similarity",
    _ANN + "descriptor_similarity",
    "scene:object features:seq/object flipped_features:seq/object vocabulary_size:int "
    "max_descriptors:int seed:seed",
)
def _() -> dict[str, Any]:
    return {**_descriptor_args(), "vocabulary_size": 8, "max_descriptors": 6000, "seed": 0}


@entry(
    "annotate.extract_features",
    _ANN + "extract_features",
    "scene:object matcher:object executor:str n_workers:int progress:bool",
    requires=(*_SYNTH, *_CV),
)
def _() -> dict[str, Any]:
    return {
        "scene": _scene_images(),
        "matcher": _matcher(),
        "executor": "serial",
        "n_workers": None,
        "progress": False,
    }


@entry("annotate.is_synthetic_folder", _ANN + "is_synthetic_folder", "folder:path")
def _() -> dict[str, Any]:
    return {"folder": tmp_dir()}


@entry("annotate.lift", _ANN + "lift", "frame:object uv sparse_radius:float")
def _() -> dict[str, Any]:
    return {"frame": _frame(), "uv": UV, "sparse_radius": 3.0}


@entry(
    "annotate.lift_depth",
    _ANN + "lift_depth",
    "frame:object uv max_relative_step:float window:int",
)
def _() -> dict[str, Any]:
    return {"frame": _frame(), "uv": UV, "max_relative_step": 0.2, "window": 1}


@functools.cache
def _depth_scene() -> Any:
    """Three small rendered views without their depth (stereo makes it from the cameras)."""
    from dataclasses import replace

    from symplane.annotate import scene_from_views
    from symplane.synthetic import make_scene, render_views

    views = render_views(make_scene("facade", seed=0), 3, size=(48, 64), seed=0)
    scene = scene_from_views(views)
    return replace(scene, frames=[replace(f, depth=None, valid=None) for f in scene.frames])


@functools.cache
def _depth_maps() -> Any:
    """Maps of the frames of ``_scene_images()`` (half their size)."""
    from symplane.annotate import DepthMaps, DepthRecord

    scene = _scene_images()
    maps = [np.full((12, 16), 30.0, np.float32) for _ in scene.frames]
    recs = [DepthRecord(f.name, "file", (12, 16), 1.0) for f in scene.frames]
    return DepthMaps("folder", maps, recs)


@functools.cache
def _depth_folder() -> Path:
    """A folder of ``.npy`` maps of ``_scene_images()``'s frames, in millimetres."""
    folder = tmp_dir() / "depth"
    folder.mkdir()
    for f in _scene_images().frames:
        np.save(folder / f"{f.name}.npy", 1000.0 * np.asarray(f.depth) * np.asarray(f.valid))
    return folder


_SMALL_STEREO = {"window": 7, "max_size": 64}


@entry(
    "annotate.DepthSettings",
    _ANN + "DepthSettings",
    "max_size:int n_neighbors:int window:int min_ncc:float step_px:float max_planes:int "
    "tolerance:float min_views:int margin:float min_texture:float plane_directions:int "
    "min_angle_deg:float",
)
def _() -> dict[str, Any]:
    return {
        "max_size": 64,
        "n_neighbors": 2,
        "window": 7,
        "min_ncc": 0.5,
        "step_px": 3.0,
        "max_planes": 64,
        "tolerance": 0.02,
        "min_views": 2,
        "margin": 1.15,
        "min_texture": 0.01,
        "plane_directions": 2,
        "min_angle_deg": 1.0,
    }


@entry(
    "annotate.stereo_depth",
    _ANN + "stereo_depth",
    "scene:object settings:object frames:seq/int executor:str n_workers:int progress:bool "
    "on_progress:callable",
    requires=(*_SYNTH, *_CV),
)
def _() -> dict[str, Any]:
    from symplane.annotate import DepthSettings

    return {
        "scene": _depth_scene(),
        "settings": DepthSettings(**_SMALL_STEREO),
        "frames": [0, 1],
        "executor": "serial",
        "n_workers": 1,
        "progress": False,
        "on_progress": lambda stage, done, total: None,
    }


@entry(
    "annotate.dense_depth",
    _ANN + "dense_depth",
    "scene:object depth:path settings:object executor:str n_workers:int progress:bool",
    requires=(*_SYNTH, *_CV),
)
def _() -> dict[str, Any]:
    return {
        "scene": _scene_images(),
        "depth": _depth_folder(),
        "settings": None,
        "executor": "serial",
        "n_workers": 1,
        "progress": False,
    }


@entry(
    "annotate.read_depth_folder",
    _ANN + "read_depth_folder",
    "folder:path scene:object align:bool",
    requires=_SYNTH,
)
def _() -> dict[str, Any]:
    return {"folder": _depth_folder(), "scene": _scene_images(), "align": True}


@entry("annotate.read_depth_map", _ANN + "read_depth_map", "path:path", requires=_SYNTH)
def _() -> dict[str, Any]:
    return {"path": _depth_folder() / f"{_scene_images().frames[0].name}.npy"}


@entry(
    "annotate.write_depth_maps",
    _ANN + "write_depth_maps",
    "folder:path depth:object",
    requires=_SYNTH,
)
def _() -> dict[str, Any]:
    return {"folder": tmp_dir() / "out", "depth": _depth_maps()}


@entry(
    "annotate.DepthMaps.apply",
    _ANN + "DepthMaps.apply",
    "scene:object",
    requires=_SYNTH,
)
def _() -> dict[str, Any]:
    return {"self": _depth_maps(), "scene": _scene_images()}


@entry("annotate.lift_sparse", _ANN + "lift_sparse", "frame:object uv radius:float")
def _() -> dict[str, Any]:
    return {"frame": _frame(), "uv": UV + 0.5, "radius": 3.0}


@entry("annotate.list_images", _ANN + "list_images", "folder:path")
def _() -> dict[str, Any]:
    return {"folder": _png().parent}


@entry(
    "annotate.load_synthetic",
    _ANN + "load_synthetic",
    "path:path point_stride:int",
    requires=_SYNTH,
)
def _() -> dict[str, Any]:
    return {"path": _saved_scene(), "point_stride": 4}


@entry("annotate.read_image", _ANN + "read_image", "path:path", requires=_CV)
def _() -> dict[str, Any]:
    return {"path": _png()}


@entry(
    "annotate.scene_from_views",
    _ANN + "scene_from_views",
    "views:seq/object reference_planes:plane point_stride:int metadata:mapping",
    requires=_SYNTH,
)
def _() -> dict[str, Any]:
    return {
        "views": list(_views()),
        "reference_planes": _scene().planes,
        "point_stride": 4,
        "metadata": {"kind": "hall"},
    }


@entry(
    "annotate.select_pairs",
    _ANN + "select_pairs",
    "n_images:int similarity n_neighbors:int within_view:bool",
)
def _() -> dict[str, Any]:
    return {
        "n_images": 3,
        "similarity": np.array([[0, 1, 5], [1, 0, 0], [5, 2, 0]], float),
        "n_neighbors": 1,
        "within_view": True,
    }


@entry(
    "annotate.frame_labels",
    _ANN + "frame_labels",
    "planes:plane frame:object crop:float min_pixels:int min_fraction:float",
)
def _() -> dict[str, Any]:
    return {
        "planes": Plane([[1.0, 0.0, 0.0], [0.0, 1.0, 0.1]], [0.0, -0.05]),
        "frame": _frame(),
        "crop": 0.8,
        "min_pixels": 10,
        "min_fraction": 0.05,
    }


@entry(
    "annotate.image_labels",
    _ANN + "image_labels",
    "annotation:plane scene:object crop:float min_pixels:int min_fraction:float",
    requires=_SYNTH,
)
def _() -> dict[str, Any]:
    return {
        "annotation": _scene().planes,
        "scene": _scene_images(),
        "crop": 0.8,
        "min_pixels": 10,
        "min_fraction": 0.05,
    }


@entry(
    "annotate.load_scene_images",
    _ANN + "load_scene_images",
    "folder:path reconstruction:path work_dir:path max_image_size:int min_registered:int "
    "log:callable deterministic:bool seed:seed",
    requires=_SYNTH,
)
def _() -> dict[str, Any]:
    return {
        "folder": _saved_scene(),
        "reconstruction": None,
        "work_dir": None,
        "max_image_size": 1600,
        "min_registered": 2,
        "log": None,
        "deterministic": True,
        "seed": 0,
    }


@entry("annotate.find_scenes", _ANN + "find_scenes", "root:path", requires=_SYNTH)
def _() -> dict[str, Any]:
    return {"root": _saved_scene().parent}


@entry(
    "annotate.BatchRecord",
    _ANN + "BatchRecord",
    "name:str status:str reason:str n_planes:int source:str resumed:bool timings:mapping",
)
def _() -> dict[str, Any]:
    return {
        "name": "a",
        "status": "ok",
        "reason": None,
        "n_planes": 2,
        "source": "synthetic",
        "resumed": False,
        "timings": {"total": 1.0},
    }


@entry("annotate.BatchRecord.from_dict", _ANN + "BatchRecord.from_dict", "d:mapping")
def _() -> dict[str, Any]:
    from symplane.annotate import BatchRecord

    return {"d": BatchRecord("a", "ok", n_planes=2, source="synthetic").to_dict()}


@functools.cache
def _batch_root() -> Path:
    """A folder holding one small saved synthetic scene."""
    from symplane.synthetic import save_scene

    root = tmp_dir()
    save_scene(root / "hall", _scene(), list(_views()))
    return root


@functools.cache
def _batch_out() -> Path:
    from symplane.annotate import annotate_many

    out = tmp_dir() / "out"
    annotate_many(_batch_root(), out, workers=1, progress=False)
    return out


@entry("annotate.read_index", _ANN + "read_index", "path:path", requires=(*_SYNTH, *_CV))
def _() -> dict[str, Any]:
    return {"path": _batch_out()}


@entry(
    "annotate.annotate_many",
    _ANN + "annotate_many",
    "scenes:path out_dir:path engine:str dask_address:str resume:bool viz:bool workers:int "
    "seed:seed progress:bool max_image_size:int min_registered:int",
    requires=(*_SYNTH, *_CV),
    timeout=20.0,
)
def _() -> dict[str, Any]:
    return {
        "scenes": _batch_root(),
        "out_dir": tmp_dir() / "out",
        "engine": "processes",
        "dask_address": None,
        "resume": False,
        "viz": False,
        "workers": 1,
        "seed": 0,
        "progress": False,
        "max_image_size": 1600,
        "min_registered": 2,
    }


# ------------------------------------------------------------------------------------ mirror
def _mirror_points() -> np.ndarray:
    """400 points on an ellipsoid with axes 3, 2, 1 (three mirror planes), read-only."""
    s = np.random.default_rng(7).normal(size=(400, 3))
    pts = s / np.linalg.norm(s, axis=1, keepdims=True) * [3.0, 2.0, 1.0]
    pts.setflags(write=False)
    return pts


MIRROR_PTS = _mirror_points()
MIRROR_NRM = MIRROR_PTS / np.array([9.0, 4.0, 1.0])  # gradient of the ellipsoid: its normals


@entry(
    "mirror.find_mirror_planes",
    "symplane.mirror.find_mirror_planes",
    "points normals max_planes:int min_score:float score_gap:float min_relative_score:float "
    "tolerance:float normal_angle_deg:float oriented:bool partial:bool samples:int "
    "max_points:int max_iter:int nms_angle_deg:float nms_offset:float rng:seed",
    torch=True,
    timeout=10.0,
)
def _() -> dict[str, Any]:
    return {
        "points": MIRROR_PTS,
        "normals": MIRROR_NRM,
        "max_planes": 3,
        "min_score": 0.58,
        "score_gap": 0.05,
        "min_relative_score": 0.9,
        "tolerance": 0.01,
        "normal_angle_deg": 20.0,
        "oriented": False,
        "partial": True,
        "samples": 1000,
        "max_points": 400,
        "max_iter": 10,
        "nms_angle_deg": 2.0,
        "nms_offset": 0.01,
        "rng": 0,
    }


@entry(
    "mirror.find_rotation_axes",
    "symplane.mirror.find_rotation_axes",
    "points_or_mesh normals max_order:int min_score:float tolerance:float "
    "normal_angle_deg:float samples:int max_points:int rng:seed",
    torch=True,
    timeout=10.0,
)
def _() -> dict[str, Any]:
    return {
        "points_or_mesh": MIRROR_PTS,
        "normals": MIRROR_NRM,
        "max_order": 6,
        "min_score": 0.8,
        "tolerance": 0.01,
        "normal_angle_deg": 20.0,
        "samples": 1000,
        "max_points": 400,
        "rng": 0,
    }


@entry(
    "mirror.mirror_error",
    "symplane.mirror.mirror_error",
    "points_or_mesh planes:plane normals samples:int tolerance:float normal_angle_deg:float "
    "oriented:bool partial:bool scale:float rng:seed",
    torch=True,
)
def _() -> dict[str, Any]:
    return {
        "points_or_mesh": MIRROR_PTS,
        "planes": Plane(np.eye(3), np.zeros(3)),
        "normals": MIRROR_NRM,
        "samples": 200,
        "tolerance": 0.01,
        "normal_angle_deg": 20.0,
        "oriented": False,
        "partial": True,
        "scale": 7.0,
        "rng": 0,
    }


@entry(
    "mirror.mirror_error@mesh",
    "symplane.mirror.mirror_error",
    "points_or_mesh:object planes:plane samples:int partial:bool rng:seed",
    requires=("trimesh",),
)
def _() -> dict[str, Any]:
    import trimesh

    return {
        "points_or_mesh": trimesh.creation.box(extents=(1.0, 2.0, 3.0)),
        "planes": Plane(np.eye(3), np.zeros(3)),
        "samples": 200,
        "partial": True,
        "rng": 0,
    }


@entry(
    "mirror.sample_surface",
    "symplane.mirror.sample_surface",
    "mesh:object n:int rng:seed",
    requires=("trimesh",),
)
def _() -> dict[str, Any]:
    import trimesh

    return {"mesh": trimesh.creation.box(extents=(1.0, 2.0, 3.0)), "n": 50, "rng": 0}


# ---------------------------------------------------------------------------- annotate.export

_EXP = "symplane.annotate.export."
_ANNOTATED = (*_SYNTH, *_CV)


@entry(
    "export.annotation_to_dict",
    _EXP + "annotation_to_dict",
    "annotation:object scene:object",
    requires=_ANNOTATED,
    nan_ok=("result/candidates/*/rms",),
)
def _() -> dict[str, Any]:
    scene, ann = _annotated()
    return {"annotation": ann, "scene": scene}


@entry(
    "export.draw_planes",
    _EXP + "draw_planes",
    "image polygons:seq/array K cam_from_world labels:tuple alpha:float thickness:int",
    requires=_CV,
)
def _() -> dict[str, Any]:
    quad = np.array([[-1.0, -1, 4], [1, -1, 4], [1, 1, 4], [-1, 1, 4]])
    return {
        "image": np.zeros((24, 32, 3), np.uint8),
        "polygons": [quad, quad + np.array([0.5, 0.0, 1.0])],
        "K": K,
        "cam_from_world": np.eye(4),
        "labels": ("a", "b"),
        "alpha": 0.35,
        "thickness": 1,
    }


@entry(
    "export.export_scene_3d",
    _EXP + "export_scene_3d",
    "scene:object annotation:object path:path band:float max_points:int max_planes:int",
    requires=_ANNOTATED,
)
def _() -> dict[str, Any]:
    scene, ann = _annotated()
    return {
        "scene": scene,
        "annotation": ann,
        "path": tmp_dir() / "s.ply",
        "band": 0.01,
        "max_points": 2000,
        "max_planes": 8,
    }


@functools.cache
def _annotation_json() -> Path:
    from symplane.annotate.export import write_annotation_json

    scene, ann = _annotated()
    return write_annotation_json(tmp_dir() / "a.json", ann, scene)


@entry(
    "export.read_annotation_json", _EXP + "read_annotation_json", "path:path", requires=_ANNOTATED
)
def _() -> dict[str, Any]:
    return {"path": _annotation_json()}


@entry(
    "export.save_plane_overlays",
    _EXP + "save_plane_overlays",
    "scene:object annotation:object out_dir:path band:float max_planes:int max_size:int",
    requires=_ANNOTATED,
)
def _() -> dict[str, Any]:
    scene, ann = _annotated()
    small = type(scene)(scene.frames[:1], scene.points, scene.colors)
    return {
        "scene": small,
        "annotation": ann,
        "out_dir": tmp_dir(),
        "band": 0.01,
        "max_planes": 8,
        "max_size": 64,
    }


@entry(
    "export.write_annotation_json",
    _EXP + "write_annotation_json",
    "path:path annotation:object scene:object",
    requires=_ANNOTATED,
)
def _() -> dict[str, Any]:
    scene, ann = _annotated()
    return {"path": tmp_dir() / "w.json", "annotation": ann, "scene": scene}


@entry("export.write_json_atomic", _EXP + "write_json_atomic", "path:path document:mapping")
def _() -> dict[str, Any]:
    return {"path": tmp_dir() / "d.json", "document": {"x": 1, "y": [1.5, 2.0]}}


# ---------------------------------------------------------------------------- annotate.colmap

_COL = "symplane.annotate.colmap."


@functools.cache
def _colmap_model() -> tuple[Path, Path]:
    """A hand-written text COLMAP model: 2 registered images of one camera, 4 points."""
    from symplane.synthetic import write_png

    root = tmp_dir()
    images, model = root / "images", root / "sparse"
    images.mkdir()
    model.mkdir()
    for name in ("a.png", "b.png"):
        write_png(images / name, IMAGE_U8)
    (model / "cameras.txt").write_text("1 PINHOLE 8 6 10 10 4 3\n")
    obs = " ".join(f"{1 + i} {2 + i % 2} {i + 1}" for i in range(4))
    (model / "images.txt").write_text(
        f"1 1 0 0 0 0 0 0 1 a.png\n{obs}\n2 1 0 0 0 0.1 0 0 1 b.png\n{obs}\n"
    )
    (model / "points3D.txt").write_text(
        "".join(f"{i + 1} {0.1 * i} {0.05 * i} 2.0 128 128 128 0.5 1 {i} 2 {i}\n" for i in range(4))
    )
    return model, images


@entry(
    "colmap.read_colmap",
    _COL + "read_colmap",
    "reconstruction:path image_dir:path min_registered:int n_images:int",
    requires=("pycolmap",),
)
def _() -> dict[str, Any]:
    model, images = _colmap_model()
    return {"reconstruction": model, "image_dir": images, "min_registered": 2, "n_images": None}


@functools.cache
def _sfm_images() -> Path:
    """Four rendered views of a facade: the smallest input COLMAP registers (about 0.4 s)."""
    from symplane.synthetic import make_scene, render_views, write_png

    folder = tmp_dir()
    for i, view in enumerate(
        render_views(make_scene("facade", seed=0), 4, size=(240, 320), seed=0)
    ):
        write_png(folder / f"{i}.png", view.rgb)
    return folder


@entry(
    "colmap.run_sfm",
    _COL + "run_sfm",
    "image_dir:path work_dir:path max_image_size:int max_num_features:int num_threads:int "
    "single_camera:bool min_registered:int verbose:bool",
    requires=("pycolmap", *_SYNTH),
    timeout=20.0,
)
def _() -> dict[str, Any]:
    return {
        "image_dir": _sfm_images(),
        "work_dir": tmp_dir(),
        "max_image_size": 320,
        "max_num_features": 512,
        "num_threads": 1,
        "single_camera": True,
        "min_registered": 2,
        "verbose": False,
    }


# ============================================================================ symplane.torch

_T = "symplane.torch."
_TORCH = ("torch",)
_HEAD_CFG = {
    "dim_in": 8,
    "features": 8,
    "out_channels": (4, 4, 8, 8),
    "intermediate_layer_idx": (0, 1, 2, 3),
}


def _tokens(n: int = 4, dim: int = 8, patches: int = 4, batch: int = 1) -> list[Any]:
    import torch

    gen = torch.Generator().manual_seed(0)
    return [torch.randn(batch, 1, 5 + patches, dim, generator=gen) for _ in range(n)]


def _zeros_images(h: int = 28, w: int = 28) -> Any:
    import torch

    return torch.zeros(1, 1, 3, h, w)


@functools.cache
def _dpt() -> Any:
    from symplane.torch import DPTHead

    return DPTHead(**_HEAD_CFG).eval()


@entry(
    "torch.DPTHead",
    _T + "DPTHead",
    "dim_in:int output_dim:int activation:str features:int out_channels:tuple "
    "intermediate_layer_idx:tuple patch_size:int pos_embed:bool down_ratio:int",
    requires=_TORCH,
)
def _() -> dict[str, Any]:
    return {
        **_HEAD_CFG,
        "output_dim": 4,
        "activation": "inv_log",
        "patch_size": 14,
        "pos_embed": True,
        "down_ratio": 1,
    }


_FWD = "aggregated_tokens_list:seq/tensor images:tensor patch_start_idx:int image_size:size"


@entry("torch.DPTHead.forward", _T + "DPTHead.forward", _FWD, requires=_TORCH)
def _() -> dict[str, Any]:
    return {
        "self": _dpt(),
        "aggregated_tokens_list": _tokens(),
        "images": _zeros_images(),
        "patch_start_idx": 5,
        "image_size": None,
    }


def _grids(channels: tuple[int, ...], size: int = 2, halve: bool = False) -> list[Any]:
    import torch

    gen = torch.Generator().manual_seed(1)
    out = []
    for k, c in enumerate(channels):
        s = max(size // 2**k, 1) if halve else size
        out.append(torch.randn(1, c, s, s, generator=gen))
    return out


@entry(
    "torch.DPTHead.forward_features",
    _T + "DPTHead.forward_features",
    "grid_features:seq/tensor image_size:size",
    requires=_TORCH,
)
def _() -> dict[str, Any]:
    return {"self": _dpt(), "grid_features": _grids((8, 8, 8, 8)), "image_size": (28, 28)}


@entry(
    "torch.DPTHead.forward_pyramid",
    _T + "DPTHead.forward_pyramid",
    "pyramid:seq/tensor image_size:size",
    requires=_TORCH,
)
def _() -> dict[str, Any]:
    return {"self": _dpt(), "pyramid": _grids((4, 4, 8, 8), 16, halve=True), "image_size": (32, 32)}


def _direct_outputs() -> dict[str, Any]:
    import torch

    return {
        "normal": torch.eye(3)[None, :2].clone(),
        "point": torch.zeros(1, 2, 3),
        "logits": torch.zeros(1, 2),
    }


def _direct_targets() -> list[Any]:
    import torch

    return [Plane(torch.tensor([[-1.0, 0.0, 0.0]]), torch.tensor([0.5]))]


_DIRECT_IO = "outputs:mapping outputs.normal:tensor outputs.point:tensor outputs.logits:tensor "
_DIRECT_IO += "targets:seq/plane"


@entry(
    "torch.DirectCriterion",
    _T + "DirectCriterion",
    "matcher:object weight_normal:float weight_point:float weight_cls:float neg_weight:float",
    requires=_TORCH,
)
def _() -> dict[str, Any]:
    from symplane.torch import DirectMatcher

    return {
        "matcher": DirectMatcher(),
        "weight_normal": 1.0,
        "weight_point": 1.0,
        "weight_cls": 1.0,
        "neg_weight": 1.0,
    }


@entry("torch.DirectCriterion.forward", _T + "DirectCriterion.forward", _DIRECT_IO, requires=_TORCH)
def _() -> dict[str, Any]:
    from symplane.torch import DirectCriterion

    return {"self": DirectCriterion(), "outputs": _direct_outputs(), "targets": _direct_targets()}


@entry(
    "torch.DirectMatcher",
    _T + "DirectMatcher",
    "cost_normal:float cost_point:float cost_class:float",
    requires=_TORCH,
)
def _() -> dict[str, Any]:
    return {"cost_normal": 1.0, "cost_point": 1.0, "cost_class": 0.0}


@entry("torch.DirectMatcher.forward", _T + "DirectMatcher.forward", _DIRECT_IO, requires=_TORCH)
def _() -> dict[str, Any]:
    from symplane.torch import DirectMatcher

    return {"self": DirectMatcher(), "outputs": _direct_outputs(), "targets": _direct_targets()}


_DPH_CFG = {
    "dim_in": 8,
    "num_queries": 3,
    "embed_dim": 8,
    "decoder_layers": 1,
    "num_heads": 2,
    "ffn_dim": 16,
    "mlp_hidden": 8,
}


@functools.cache
def _direct_head() -> Any:
    from symplane.torch import DirectPlaneHead

    return DirectPlaneHead(**_DPH_CFG).eval()


@entry(
    "torch.DirectPlaneHead",
    _T + "DirectPlaneHead",
    "dim_in:int num_queries:int embed_dim:int decoder_layers:int num_heads:int ffn_dim:int "
    "dropout:float memory_layer_idx:int memory_include_special_tokens:bool memory_dim:int "
    "patch_size:int mlp_hidden:int",
    requires=_TORCH,
)
def _() -> dict[str, Any]:
    return {
        **_DPH_CFG,
        "dropout": 0.0,
        "memory_layer_idx": -1,
        "memory_include_special_tokens": False,
        "memory_dim": None,
        "patch_size": 14,
    }


@entry("torch.DirectPlaneHead.forward", _T + "DirectPlaneHead.forward", _FWD, requires=_TORCH)
def _() -> dict[str, Any]:
    return {
        "self": _direct_head(),
        "aggregated_tokens_list": _tokens(2),
        "images": _zeros_images(),
        "patch_start_idx": 5,
        "image_size": None,
    }


@entry(
    "torch.DirectPlaneHead.forward_memory",
    _T + "DirectPlaneHead.forward_memory",
    "memory:tensor memory_pos:tensor",
    requires=_TORCH,
)
def _() -> dict[str, Any]:
    import torch

    return {
        "self": _direct_head(),
        "memory": torch.randn(1, 6, 8),
        "memory_pos": torch.zeros(1, 6, 8),
    }


@functools.cache
def _tiny() -> Any:
    from symplane.torch import TinyVGGT

    return TinyVGGT(embed_dim=8, depth=2, num_heads=2, features=8).eval()


_SH_CFG = {
    "num_queries": 2,
    "embed_dim": 8,
    "decoder_layers": 1,
    "num_heads": 2,
    "ffn_dim": 16,
    "film_mlp_hidden": 8,
    "cls_hidden": 8,
}


@functools.cache
def _detector() -> Any:
    from symplane.torch import FrozenBackboneDetector, SymmetryHead

    tiny = _tiny()
    head = SymmetryHead(**tiny.head_config(), **_SH_CFG)
    return FrozenBackboneDetector(tiny.aggregator, head, point_head=tiny.point_head)


@entry(
    "torch.FrozenBackboneDetector",
    _T + "FrozenBackboneDetector",
    "backbone:object head:object point_head:object autocast_dtype:dtype",
    requires=_TORCH,
)
def _() -> dict[str, Any]:
    det = _detector()
    return {
        "backbone": det.backbone,
        "head": det.head,
        "point_head": _tiny().point_head,
        "autocast_dtype": None,
    }


def _rand_images() -> Any:
    import torch

    return torch.rand(1, 1, 3, 28, 28, generator=torch.Generator().manual_seed(0))


for _m in ("forward", "backbone_outputs"):
    entry(
        f"torch.FrozenBackboneDetector.{_m}",
        f"{_T}FrozenBackboneDetector.{_m}",
        "images:tensor",
        requires=_TORCH,
    )(lambda: {"self": _detector(), "images": _rand_images()})


@entry(
    "torch.FrozenBackboneDetector.train",
    _T + "FrozenBackboneDetector.train",
    "mode:bool",
    requires=_TORCH,
)
def _() -> dict[str, Any]:
    return {"self": _detector(), "mode": False}


def _sym_outputs() -> dict[str, Any]:
    import torch

    gen = torch.Generator().manual_seed(2)
    return {
        "sdf": torch.randn(1, 2, 4, 4, generator=gen),
        "conf": torch.full((1, 2, 4, 4), 1.5),
        "logits": torch.zeros(1, 2),
    }


def _sym_targets() -> list[Any]:
    import torch

    return [{"sdf": torch.ones(1, 4, 4), "valid": torch.ones(4, 4, dtype=torch.bool)}]


_SYM_IO = "outputs:mapping outputs.sdf:tensor outputs.conf:tensor outputs.logits:tensor "
_SYM_IO += "targets:seq/mapping targets.0.sdf:tensor targets.0.valid:tensor"


@entry(
    "torch.SymmetryCriterion",
    _T + "SymmetryCriterion",
    "matcher:object alpha:float weight_sdf:float weight_cls:float neg_weight:float "
    "loss_points:int seed:seed",
    requires=_TORCH,
)
def _() -> dict[str, Any]:
    from symplane.torch import SymmetryMatcher

    return {
        "matcher": SymmetryMatcher(num_points=None),
        "alpha": 0.2,
        "weight_sdf": 1.0,
        "weight_cls": 1.0,
        "neg_weight": 1.0,
        "loss_points": None,
        "seed": 0,
    }


@entry(
    "torch.SymmetryCriterion.forward", _T + "SymmetryCriterion.forward", _SYM_IO, requires=_TORCH
)
def _() -> dict[str, Any]:
    from symplane.torch import SymmetryCriterion, SymmetryMatcher

    crit = SymmetryCriterion(SymmetryMatcher(num_points=None))
    return {"self": crit, "outputs": _sym_outputs(), "targets": _sym_targets()}


_SYMH_CFG = {
    "dim_in": 16,
    "num_queries": 3,
    "embed_dim": 16,
    "decoder_layers": 1,
    "num_heads": 2,
    "ffn_dim": 32,
    "features": 8,
    "out_channels": (4, 4, 8, 8),
    "intermediate_layer_idx": (0, 1, 2, 3),
    "film_mlp_hidden": 8,
    "cls_hidden": 8,
}


@functools.cache
def _sym_head() -> Any:
    from symplane.torch import SymmetryHead

    return SymmetryHead(**_SYMH_CFG).eval()


@entry("torch.SymmetryHeadConfig.from_dict", _T + "SymmetryHeadConfig.from_dict", "values:dict",
       requires=_TORCH)  # fmt: skip
def _() -> dict[str, Any]:
    return {"values": {"num_queries": 2, "out_channels": [4, 4, 8, 8]}}


@entry(
    "torch.SymmetryHeadConfig",
    _T + "SymmetryHeadConfig",
    "dim_in:int num_queries:int embed_dim:int film_target:str out_channels:tuple",
    requires=_TORCH,
)
def _() -> dict[str, Any]:
    # a plain record: its values are checked when a head is built (the SymmetryHead entry)
    return {"dim_in": 16, "num_queries": 3, "embed_dim": 16, "film_target": "path",
            "out_channels": (4, 4, 8, 8)}  # fmt: skip


@entry(
    "torch.SymmetryHead",
    _T + "SymmetryHead",
    "dim_in:int num_queries:int embed_dim:int decoder_layers:int num_heads:int ffn_dim:int "
    "dropout:float features:int out_channels:tuple intermediate_layer_idx:tuple "
    "memory_layer_idx:int memory_include_special_tokens:bool memory_dim:int patch_size:int "
    "pos_embed:bool film_mlp_hidden:int film_init:str film_target:str sdf_activation:str "
    "cls_hidden:int cls_prior:float down_ratio:int checkpoint_fusion:bool "
    "instance_chunk_size:int",
    requires=_TORCH,
)
def _() -> dict[str, Any]:
    return {
        **_SYMH_CFG,
        "dropout": 0.0,
        "memory_layer_idx": -1,
        "memory_include_special_tokens": False,
        "memory_dim": None,
        "patch_size": 14,
        "pos_embed": True,
        "film_init": "zero",
        "film_target": "path",
        "sdf_activation": "linear",
        "cls_prior": None,
        "down_ratio": 1,
        "checkpoint_fusion": False,
        "instance_chunk_size": None,
    }


@entry(
    "torch.SymmetryHead.forward",
    _T + "SymmetryHead.forward",
    _FWD + " return_film:bool",
    requires=_TORCH,
)
def _() -> dict[str, Any]:
    return {
        "self": _sym_head(),
        "aggregated_tokens_list": _tokens(dim=16, patches=6),
        "images": _zeros_images(28, 42),
        "patch_start_idx": 5,
        "image_size": None,
        "return_film": False,
    }


_MEM = " memory:tensor image_size:size num_frames:int memory_pos:tensor return_film:bool"


def _memory(n: int, dim: int) -> Any:
    import torch

    return torch.randn(1, n, dim, generator=torch.Generator().manual_seed(3))


@entry(
    "torch.SymmetryHead.forward_features",
    _T + "SymmetryHead.forward_features",
    "grid_features:seq/tensor" + _MEM,
    requires=_TORCH,
)
def _() -> dict[str, Any]:
    import torch

    return {
        "self": _sym_head(),
        "grid_features": _grids((16, 16, 16, 16)),
        "memory": _memory(4, 16),
        "image_size": (28, 28),
        "num_frames": 1,
        "memory_pos": torch.zeros(1, 4, 16),
        "return_film": False,
    }


@entry(
    "torch.SymmetryHead.forward_pyramid",
    _T + "SymmetryHead.forward_pyramid",
    "pyramid:seq/tensor" + _MEM,
    requires=_TORCH,
)
def _() -> dict[str, Any]:
    import torch

    return {
        "self": _sym_head(),
        "pyramid": _grids((4, 4, 8, 8), 16, halve=True),
        "memory": _memory(4, 16),
        "image_size": (32, 32),
        "num_frames": 1,
        "memory_pos": torch.zeros(1, 4, 16),
        "return_film": False,
    }


@entry(
    "torch.SymmetryMatcher",
    _T + "SymmetryMatcher",
    "alpha:float cost_sdf:float cost_class:float num_points:int seed:seed sign_invariant:bool",
    requires=_TORCH,
)
def _() -> dict[str, Any]:
    return {
        "alpha": 0.2,
        "cost_sdf": 1.0,
        "cost_class": 0.0,
        "num_points": 8,
        "seed": 0,
        "sign_invariant": False,
    }


@entry(
    "torch.SymmetryMatcher.cost_matrix",
    _T + "SymmetryMatcher.cost_matrix",
    "sdf:tensor conf:tensor logits:tensor target_sdf:tensor valid:tensor",
    requires=_TORCH,
)
def _() -> dict[str, Any]:
    import torch

    from symplane.torch import SymmetryMatcher

    out = _sym_outputs()
    return {
        "self": SymmetryMatcher(num_points=None),
        "sdf": out["sdf"][0],
        "conf": out["conf"][0],
        "logits": out["logits"][0],
        "target_sdf": torch.ones(1, 4, 4),
        "valid": torch.ones(4, 4, dtype=torch.bool),
    }


@entry("torch.SymmetryMatcher.forward", _T + "SymmetryMatcher.forward", _SYM_IO, requires=_TORCH)
def _() -> dict[str, Any]:
    from symplane.torch import SymmetryMatcher

    return {
        "self": SymmetryMatcher(num_points=None),
        "outputs": _sym_outputs(),
        "targets": _sym_targets(),
    }


@entry(
    "torch.TinyAggregator",
    _T + "TinyAggregator",
    "embed_dim:int depth:int num_heads:int patch_size:int mlp_ratio:float",
    requires=_TORCH,
)
def _() -> dict[str, Any]:
    return {"embed_dim": 8, "depth": 2, "num_heads": 2, "patch_size": 14, "mlp_ratio": 2.0}


@entry(
    "torch.TinyAggregator.forward", _T + "TinyAggregator.forward", "images:tensor", requires=_TORCH
)
def _() -> dict[str, Any]:
    return {"self": _tiny().aggregator, "images": _rand_images()}


@entry(
    "torch.TinyVGGT",
    _T + "TinyVGGT",
    "embed_dim:int depth:int num_heads:int patch_size:int features:int out_channels:tuple",
    requires=_TORCH,
)
def _() -> dict[str, Any]:
    return {
        "embed_dim": 8,
        "depth": 2,
        "num_heads": 2,
        "patch_size": 14,
        "features": 8,
        "out_channels": None,
    }


@entry("torch.TinyVGGT.forward", _T + "TinyVGGT.forward", "images:tensor", requires=_TORCH)
def _() -> dict[str, Any]:
    return {"self": _tiny(), "images": _rand_images()}


def _extract_io() -> dict[str, Any]:
    import torch

    gen = torch.Generator().manual_seed(4)
    pm = torch.randn(1, 6, 6, 3, dtype=torch.float64, generator=gen)
    truth = Plane(torch.eye(3, dtype=torch.float64)[:2], torch.zeros(2, dtype=torch.float64))
    return {
        "outputs": {
            "sdf": sp.sdf_map(pm[:, None], truth),
            "conf": torch.full((1, 2, 6, 6), 3.0),
            "logits": torch.tensor([[1.0, -1.0]]),
        },
        "point_map": pm,
        "valid": torch.ones(1, 6, 6, dtype=torch.bool),
    }


_EXTRACT = (
    "outputs:mapping outputs.sdf:tensor outputs.conf:tensor outputs.logits:tensor "
    "point_map:tensor valid:tensor logit_threshold:float conf_threshold:float min_pixels:int "
    "weighting:str duplicate_tol:tuple"
)
for _f in ("extract_detections", "extract_planes"):
    entry(f"torch.{_f}", _T + _f, _EXTRACT, requires=_TORCH)(
        lambda: {
            **_extract_io(),
            "logit_threshold": 0.0,
            "conf_threshold": 2.0,
            "min_pixels": 4,
            "weighting": "uniform",
            "duplicate_tol": (5.0, 0.02),
        }
    )


@entry(
    "torch.extract_direct_planes",
    _T + "extract_direct_planes",
    "outputs:mapping outputs.normal:tensor outputs.offset:tensor outputs.logits:tensor "
    "logit_threshold:float duplicate_tol:tuple",
    requires=_TORCH,
)
def _() -> dict[str, Any]:
    import torch

    out = {
        "normal": torch.eye(3)[None, :2].clone(),
        "offset": torch.zeros(1, 2),
        "logits": torch.tensor([[1.0, -1.0]]),
    }
    return {"outputs": out, "logit_threshold": 0.0, "duplicate_tol": (5.0, 0.02)}


@entry(
    "torch.load_vggt_point_head",
    _T + "load_vggt_point_head",
    "head:object state_dict:mapping prefix:str",
    requires=_TORCH,
)
def _() -> dict[str, Any]:
    from symplane.torch import DPTHead, SymmetryHead

    cfg = {"dim_in": 8, "features": 8, "out_channels": (4, 4, 8, 8)}
    state = {f"point_head.{k}": v for k, v in DPTHead(**cfg).state_dict().items()}
    head = SymmetryHead(
        **cfg, num_queries=2, embed_dim=8, num_heads=2, ffn_dim=8, film_mlp_hidden=8, cls_hidden=8
    )
    return {"head": head, "state_dict": state, "prefix": None}


# ============================================================================ training data
# symplane.augment.fit_size / patch_size, symplane.dataset, annotate.training_samples, and
# symplane.torch's dataset, checkpoint and VGGT helpers (issue 21).

_DS = "symplane.dataset."


def _ds_sample() -> Any:
    from symplane.augment import DetectionSample

    f = _sample_fields()
    return DetectionSample(
        np.zeros((*f["points"].shape[:2], 3), np.uint8),
        f["points"],
        f["valid"],
        f["planes"],
        f["visible"],
        f["K"],
    )


def _ds_entries() -> list[Any]:
    from symplane.dataset import DatasetEntry

    s = _ds_sample()
    return [DatasetEntry("a", "v0", s, {"kind": "hall"}), DatasetEntry("b", "v0", s)]


@functools.cache
def _ds_folder() -> Path:
    from symplane.dataset import write_dataset

    root = tmp_dir() / "dataset"
    write_dataset(root, _ds_entries(), splits={"a": "train", "b": "test"})
    return root


def _ds_index() -> Any:
    from symplane.dataset import read_dataset

    return read_dataset(_ds_folder())


@entry("augment.fit_size", _AUG + "fit_size", "sample:object size:size multiple:int")
def _() -> dict[str, Any]:
    return {"sample": _sample(), "size": (4, 4), "multiple": 2}


@entry("augment.patch_size", _AUG + "patch_size", "height:int width:int long_side:int multiple:int")
def _() -> dict[str, Any]:
    return {"height": 2448, "width": 3264, "long_side": 518, "multiple": 14}


@entry(
    "dataset.split_scenes",
    _DS + "split_scenes",
    "scenes:seq/str test_fraction:float val_fraction:float seed:seed",
)
def _() -> dict[str, Any]:
    return {
        "scenes": ["a", "b", "c", "d", "e"],
        "test_fraction": 0.2,
        "val_fraction": 0.2,
        "seed": 0,
    }


@entry(
    "dataset.write_dataset",
    _DS + "write_dataset",
    "folder:path entries:seq/object splits:str metadata:mapping overwrite:bool",
)
def _() -> dict[str, Any]:
    return {
        "folder": tmp_dir() / "out",
        "entries": _ds_entries(),
        "splits": "train",
        "metadata": {"made_by": "fuzz"},
        "overwrite": True,
    }


@entry("dataset.read_dataset", _DS + "read_dataset", "folder:path")
def _() -> dict[str, Any]:
    return {"folder": _ds_folder()}


@entry("dataset.DatasetIndex.load", _DS + "DatasetIndex.load", "index:int")
def _() -> dict[str, Any]:
    return {"self": _ds_index(), "index": 1}


@entry("dataset.DatasetIndex.scenes", _DS + "DatasetIndex.scenes", "split:str")
def _() -> dict[str, Any]:
    return {"self": _ds_index(), "split": "train"}


@entry("dataset.DatasetIndex.select", _DS + "DatasetIndex.select", "split:str")
def _() -> dict[str, Any]:
    return {"self": _ds_index(), "split": "test"}


@entry(
    "dataset.view_entries",
    _DS + "view_entries",
    "views:seq/object scene:str tags:mapping",
    requires=_SYNTH,
)
def _() -> dict[str, Any]:
    return {"views": list(_views()), "scene": "s", "tags": {"kind": "facade"}}


@entry(
    "annotate.training_samples",
    _ANN + "training_samples",
    "annotation:plane scene:object max_size:int crop:float min_pixels:int min_fraction:float",
    requires=_SYNTH,
)
def _() -> dict[str, Any]:
    return {
        "annotation": _scene().planes,
        "scene": _scene_images(),
        "max_size": 16,
        "crop": 0.8,
        "min_pixels": 10,
        "min_fraction": 0.05,
    }


def _tiny_parts() -> tuple[Any, Any, dict[str, Any]]:
    import torch

    from symplane.torch import SymmetryHead, TinyVGGT

    torch.manual_seed(0)
    cfg = {"embed_dim": 8, "depth": 1, "num_heads": 2, "features": 8}
    backbone = TinyVGGT(**cfg)
    head = SymmetryHead(
        **backbone.head_config(),
        num_queries=1,
        embed_dim=4,
        decoder_layers=1,
        num_heads=1,
        ffn_dim=4,
        film_mlp_hidden=4,
        cls_hidden=4,
    )
    return backbone, head, cfg


@functools.cache
def _checkpoint() -> Path:
    from symplane.torch import save_detector

    backbone, head, cfg = _tiny_parts()
    return save_detector(
        tmp_dir() / "detector.pt", backbone, head, backbone_config=cfg, image_size=(14, 14)
    )


@entry(
    "torch.collate_samples",
    _T + "collate_samples",
    "samples:seq/object dtype:dtype",
    requires=_TORCH,
)
def _() -> dict[str, Any]:
    import torch

    return {"samples": [_ds_sample(), _ds_sample()], "dtype": torch.float32}


@entry(
    "torch.PlaneDataset",
    _T + "PlaneDataset",
    "folder:path split:str size:size augment:bool seed:seed transform:callable",
    requires=_TORCH,
)
def _() -> dict[str, Any]:
    return {
        "folder": _ds_folder(),
        "split": "train",
        "size": (14, 14),
        "augment": True,
        "seed": 0,
        "transform": lambda s: s,
    }


def _plane_dataset() -> Any:
    from symplane.torch import PlaneDataset

    return PlaneDataset(_ds_folder())


@entry("torch.PlaneDataset.record", _T + "PlaneDataset.record", "i:int", requires=_TORCH)
def _() -> dict[str, Any]:
    return {"self": _plane_dataset(), "i": 1}


@entry("torch.PlaneDataset.set_epoch", _T + "PlaneDataset.set_epoch", "epoch:int", requires=_TORCH)
def _() -> dict[str, Any]:
    return {"self": _plane_dataset(), "epoch": 2}


@entry(
    "torch.compare_state_dict",
    _T + "compare_state_dict",
    "module:object state_dict:mapping",
    requires=_TORCH,
)
def _() -> dict[str, Any]:
    import torch

    return {"module": torch.nn.Linear(2, 3), "state_dict": torch.nn.Linear(2, 4).state_dict()}


@entry(
    "torch.save_detector",
    _T + "save_detector",
    "path:path backbone:object head:object backbone_config:mapping head_config:mapping "
    "image_size:size logit_threshold:float conf_threshold:float metadata:mapping",
    requires=_TORCH,
    timeout=20.0,
)
def _() -> dict[str, Any]:
    backbone, head, cfg = _tiny_parts()
    return {
        "path": tmp_dir() / "d.pt",
        "backbone": backbone,
        "head": head,
        "backbone_config": cfg,
        "head_config": head.config.to_dict(),
        "image_size": (14, 14),
        "logit_threshold": -0.5,
        "conf_threshold": 2.0,
        "metadata": {"by": "fuzz"},
    }


@entry(
    "torch.load_detector",
    _T + "load_detector",
    "path:path vggt_weights:path",
    requires=_TORCH,
    timeout=20.0,
)
def _() -> dict[str, Any]:
    return {"path": _checkpoint(), "vggt_weights": None}


@entry(
    "torch.Detector.detect",
    _T + "Detector.detect",
    "images:seq/array",
    requires=_TORCH,
    timeout=20.0,
)
def _() -> dict[str, Any]:
    from symplane.torch import load_detector

    return {"self": load_detector(_checkpoint()), "images": [IMAGE_U8.copy()]}


@entry("torch.Detector.prepare", _T + "Detector.prepare", "image", requires=_TORCH, timeout=20.0)
def _() -> dict[str, Any]:
    from symplane.torch import load_detector

    return {"self": load_detector(_checkpoint()), "image": IMAGE_U8.copy()}


@entry(
    "torch.vggt_head_config",
    _T + "vggt_head_config",
    "embed_dim:int depth:int features:int out_channels:tuple patch_size:int",
    requires=_TORCH,
)
def _() -> dict[str, Any]:
    return {
        "embed_dim": 64,
        "depth": 4,
        "features": 32,
        "out_channels": (16, 32, 64, 64),
        "patch_size": 14,
    }


@entry(
    "torch.build_vggt",
    _T + "build_vggt",
    "img_size:int patch_size:int embed_dim:int depth:int num_heads:int patch_embed:str "
    "features:int out_channels:tuple",
    requires=(*_TORCH, "vggt"),
    timeout=30.0,
)
def _() -> dict[str, Any]:
    return {
        "img_size": 28,
        "patch_size": 14,
        "embed_dim": 16,
        "depth": 2,
        "num_heads": 2,
        "patch_embed": "conv",
        "features": 8,
        "out_channels": (4, 8, 16, 16),
    }


def by_name() -> dict[str, Entry]:
    """The registry as a dict (names are unique)."""
    out = {e.name: e for e in ENTRIES}
    assert len(out) == len(ENTRIES), "duplicate entry names"
    return out


# ------------------------------------------------------------------------------ outcome log


@dataclass
class Outcome:
    """What the examples of one (function, argument, fault) combination gave."""

    function: str
    argument: str
    category: str
    fault: str
    calls: int = 0
    failure: str | None = None


#: Filled by ``test_fuzz_api.test_fault``; written by conftest.py when SYMPLANE_FUZZ_REPORT is set.
OUTCOMES: dict[str, Outcome] = {}


def record(case_id: str, function: str, argument: str, fault: Any, failure: str | None) -> None:
    """Log one example's outcome; the first failure of a combination is kept."""
    out = OUTCOMES.setdefault(case_id, Outcome(function, argument, fault.category, fault.name))
    out.calls += 1
    if failure is not None and out.failure is None:
        out.failure = failure
