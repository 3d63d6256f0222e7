"""A trained detector in one file: the frozen backbone, the head, their configurations.

:func:`save_detector` writes a checkpoint that :func:`load_detector` (and ``symplane detect``)
turns back into a :class:`Detector`, with nothing else to know: the file holds the format and
version, each part's kind and constructor arguments, their weights, the input size and the
thresholds of Eq. 9. It holds only tensors, numbers, strings, lists and dicts, so it is read
with ``torch.load(weights_only=True)``: loading a checkpoint never runs code from it.

Format ``"symplane-detector"``, version 1 (a dict)::

    {"format": "symplane-detector", "version": 1,
     "backbone": {"kind": "tiny", "config": {...TinyVGGT arguments}, "state_dict": {...}}
               | {"kind": "vggt", "config": {...build_vggt arguments}},  # weights: a path
     "head": {"kind": "symmetry", "config": {...SymmetryHead arguments}, "state_dict": {...}},
     "image_size": [H, W],                      # what the head was trained at
     "thresholds": {"logit": -0.5, "conf": 2.0},
     "metadata": {...}}

A VGGT backbone's weights (about 5 GB) are not copied into the checkpoint: ``load_detector``
takes them as a path (``vggt_weights``), and needs the ``vggt`` package
(:func:`~symplane.torch.build_vggt`).

When a state dict does not fit the architecture its configuration builds (a checkpoint of
another version, a hand-edited configuration, the weights of another model), the error lists
the missing, unexpected and mis-shaped tensors by name (:func:`compare_state_dict`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import torch
from torch import Tensor, nn

from .._internal.checks import check_instance, check_real
from .._internal.io import atomic_open, check_path
from ..augment import DetectionSample, fit_size
from ..errors import (
    ArgumentTypeError,
    FileFormatError,
    InvalidArgumentError,
    ShapeError,
    SymplaneError,
)
from ..plane import Plane
from ._checks import check_state_dict
from .backbone import TinyVGGT
from .extract import DEFAULT_CONF_THRESHOLD, DEFAULT_LOGIT_THRESHOLD, extract_detections
from .head import SymmetryHead
from .vggt import FrozenBackboneDetector, build_vggt, key_differences

__all__ = [
    "DETECTOR_FORMAT",
    "DETECTOR_VERSION",
    "Detector",
    "ImageDetections",
    "StateDictDiff",
    "compare_state_dict",
    "load_detector",
    "save_detector",
]

#: The ``format`` field of a detector checkpoint.
DETECTOR_FORMAT = "symplane-detector"
#: The checkpoint version :func:`save_detector` writes.
DETECTOR_VERSION = 1


class StateDictDiff(NamedTuple):
    """How a state dict differs from a module's own (:func:`compare_state_dict`).

    Attributes
    ----------
    missing : tuple of str
        The module's tensors that the state dict lacks.
    unexpected : tuple of str
        Tensors of the state dict that the module does not have.
    mismatched : tuple of (str, tuple, tuple)
        ``(name, shape in the state dict, shape in the module)`` of tensors of another shape.

    Shapes
    ------
    - not applicable

    Examples
    --------
    >>> d = StateDictDiff(("a.weight",), (), (("b.bias", (3,), (4,)),))
    >>> bool(d), d.describe()
    (True, 'missing a.weight; mis-shaped b.bias (3,) instead of (4,)')
    """

    missing: tuple[str, ...]
    unexpected: tuple[str, ...]
    mismatched: tuple[tuple[str, tuple[int, ...], tuple[int, ...]], ...]

    def __bool__(self) -> bool:
        return bool(self.missing or self.unexpected or self.mismatched)

    def describe(self) -> str:
        """The differences in one line, each kind's names listed (the first few).

        Returns
        -------
        str
            ``"missing a, b; unexpected c; mis-shaped d (3,) instead of (4,)"``, or ``"none"``.
        """
        parts = key_differences(self.missing, self.unexpected, self.mismatched)
        return "; ".join(parts) if parts else "none"


def compare_state_dict(module: nn.Module, state_dict: Mapping[str, Any]) -> StateDictDiff:
    """Which tensors of ``state_dict`` are missing from, foreign to or mis-shaped for ``module``.

    Parameters
    ----------
    module : nn.Module
        The architecture.
    state_dict : mapping of str to Tensor
        The weights meant for it.

    Returns
    -------
    StateDictDiff
        Empty (false) when ``module.load_state_dict(state_dict)`` would load every tensor.

    Raises
    ------
    ArgumentTypeError
        If ``module`` is not an ``nn.Module`` or ``state_dict`` not a mapping of str to
        tensors.

    Shapes
    ------
    - not applicable

    Examples
    --------
    >>> a, b = nn.Linear(2, 3), nn.Linear(2, 4)
    >>> compare_state_dict(a, b.state_dict()).describe()
    'mis-shaped weight (4, 2) instead of (3, 2), bias (4,) instead of (3,)'
    """
    func = "compare_state_dict"
    check_instance(module, nn.Module, func, name="module")
    check_state_dict(state_dict, func)
    own = module.state_dict()
    missing = tuple(k for k in own if k not in state_dict)
    unexpected = tuple(k for k in state_dict if k not in own)
    mismatched = tuple(
        (k, tuple(v.shape), tuple(own[k].shape))
        for k, v in state_dict.items()
        if k in own and tuple(v.shape) != tuple(own[k].shape)
    )
    return StateDictDiff(missing, unexpected, mismatched)


def _jsonable(value: Any, func: str, name: str) -> Any:
    """A config value as plain Python (tuples become lists), or an ArgumentTypeError."""
    if isinstance(value, bool | int | float | str) or value is None:
        return value
    if isinstance(value, list | tuple):
        return [_jsonable(v, func, name) for v in value]
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v, func, name) for k, v in value.items()}
    raise ArgumentTypeError(
        f"{func}: `{name}` must hold numbers, strings, lists and dicts; got "
        f"{type(value).__name__} {value!r}"
    )


def _check_size_in_patches(value: Any, func: str) -> tuple[int, int]:
    if not isinstance(value, tuple | list) or len(value) != 2:
        raise InvalidArgumentError(f"{func}: `image_size` must be (H, W); got {value!r}")
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, int) or v < 14 or v % 14:
            raise InvalidArgumentError(
                f"{func}: `image_size` must be two multiples of 14; got {tuple(value)!r}"
            )
        out.append(int(v))
    return out[0], out[1]


def save_detector(
    path: str | Path,
    backbone: TinyVGGT,
    head: SymmetryHead,
    *,
    backbone_config: Mapping[str, Any],
    head_config: Mapping[str, Any] | None = None,
    image_size: tuple[int, int],
    logit_threshold: float = DEFAULT_LOGIT_THRESHOLD,
    conf_threshold: float = DEFAULT_CONF_THRESHOLD,
    metadata: Mapping[str, Any] | None = None,
) -> Path:
    """Write a trained detector (frozen :class:`~symplane.torch.TinyVGGT` and head) to ``path``.

    The configurations must rebuild the given modules: ``TinyVGGT(**backbone_config)`` and
    ``SymmetryHead(**head_config)`` are built and compared, tensor by tensor, before anything
    is written. The file is replaced atomically.

    Parameters
    ----------
    path : str or Path
        The checkpoint file (``.pt``).
    backbone : TinyVGGT
        The frozen backbone (aggregator and point head).
    head : SymmetryHead
        The trained head.
    backbone_config : dict
        The backbone's constructor arguments.
    head_config : dict, optional
        The head's (default: its ``config``, :class:`~symplane.torch.SymmetryHeadConfig`).
    image_size : (int, int)
        The input size the head was trained at (multiples of 14).
    logit_threshold, conf_threshold : float
        Eq. 9's thresholds to detect with.
    metadata : dict, optional
        Anything else to keep (numbers, strings, lists, dicts).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    InvalidArgumentError
        If a configuration does not rebuild its module (the message lists the tensors that
        differ), or ``image_size`` is not two multiples of 14.
    ArgumentTypeError
        If a module is of another class or a configuration holds other values.

    Shapes
    ------
    - not applicable

    Examples
    --------
    >>> import tempfile
    >>> cfg = dict(embed_dim=16, depth=2, num_heads=2, features=8)
    >>> tiny = TinyVGGT(**cfg)
    >>> head_cfg = dict(**tiny.head_config(), num_queries=2, embed_dim=8, decoder_layers=1,
    ...                 num_heads=2, ffn_dim=16, film_mlp_hidden=8, cls_hidden=8)
    >>> path = save_detector(tempfile.mkdtemp() + "/d.pt", tiny, SymmetryHead(**head_cfg),
    ...                      backbone_config=cfg, head_config=head_cfg, image_size=(28, 28))
    >>> load_detector(path).image_size
    (28, 28)
    """
    func = "save_detector"
    p = check_path(path, func)
    check_instance(backbone, TinyVGGT, func, name="backbone")
    check_instance(head, SymmetryHead, func, name="head")
    bcfg = _jsonable(
        check_instance(backbone_config, Mapping, func, name="backbone_config"),
        func,
        "backbone_config",
    )
    given = head.config.to_dict() if head_config is None else head_config
    hcfg = _jsonable(check_instance(given, Mapping, func, name="head_config"), func, "head_config")
    size = _check_size_in_patches(image_size, func)
    logit = check_real(logit_threshold, func, "logit_threshold")
    conf = check_real(conf_threshold, func, "conf_threshold")
    if metadata is not None:
        check_instance(metadata, Mapping, func, name="metadata")
    meta = _jsonable(metadata or {}, func, "metadata")
    for name, cls, cfg, module in (
        ("backbone", TinyVGGT, bcfg, backbone),
        ("head", SymmetryHead, hcfg, head),
    ):
        try:
            built = cls(**cfg)
        except (TypeError, SymplaneError) as err:
            raise InvalidArgumentError(f"{func}: `{name}_config` does not build: {err}") from None
        diff = compare_state_dict(built, module.state_dict())
        if diff:
            raise InvalidArgumentError(
                f"{func}: `{name}_config` builds another {cls.__name__} than `{name}`: "
                f"{diff.describe()}"
            )
    doc = {
        "format": DETECTOR_FORMAT,
        "version": DETECTOR_VERSION,
        "backbone": {"kind": "tiny", "config": bcfg, "state_dict": backbone.state_dict()},
        "head": {"kind": "symmetry", "config": hcfg, "state_dict": head.state_dict()},
        "image_size": list(size),
        "thresholds": {"logit": logit, "conf": conf},
        "metadata": meta,
    }
    with atomic_open(p, "wb") as fh:
        torch.save(doc, fh)
    return p


@dataclass(frozen=True, eq=False)
class ImageDetections:
    """What :meth:`Detector.detect` finds in one image.

    Attributes
    ----------
    planes : Plane
        The detected planes in the frame of the backbone's point map (the image's camera,
        OpenCV axes, in the backbone's normalised units), ``(K,)``.
    scores : ndarray
        ``sigmoid(logit)`` of each plane, its confidence, ``(K,)``.
    logits : ndarray
        The logit of each plane, ``(K,)``.
    image : ndarray of uint8
        The network's input: the image resized and centre-cropped to the input size.
    points : ndarray
        The backbone's point map of that input, ``(H, W, 3)``.
    points_conf : ndarray
        Its confidence, ``(H, W)``.
    K : ndarray
        Intrinsics fitted to the point map (least squares), ``(3, 3)``.

    Shapes
    ------
    - see the attributes
    """

    planes: Plane[Any]
    scores: Any
    logits: Any
    image: Any
    points: Any
    points_conf: Any
    K: Any


def fit_intrinsics(points: Any, weight: Any) -> Any:
    """``K`` whose projection best maps each point to its pixel (least squares, no skew).

    Solves ``u = fx x / z + cx`` and ``v = fy y / z + cy`` over the pixels with ``weight``
    (points in front of the camera). Returns the identity when fewer than 3 pixels qualify.
    """
    h, w = points.shape[:2]
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    z = points[..., 2]
    ok = np.asarray(weight, bool) & np.isfinite(points).all(-1) & (z > 1e-6)
    k = np.eye(3)
    if ok.sum() < 3:
        return k
    for axis, pix in ((0, u), (1, v)):
        x = points[..., axis][ok] / z[ok]
        a = np.stack([x, np.ones_like(x)], axis=1)
        (f, c), *_ = np.linalg.lstsq(a, pix[ok], rcond=None)
        k[axis, axis], k[axis, 2] = f, c
    return k


class Detector(nn.Module):
    """A loaded detector: frozen backbone and point head, the head, input size, thresholds.

    Built by :func:`load_detector`. Its ``model`` is a
    :class:`~symplane.torch.FrozenBackboneDetector`; :meth:`detect` runs it on photos.

    Parameters
    ----------
    model : FrozenBackboneDetector
        Backbone, point head and head.
    image_size : (int, int)
        The input size.
    logit_threshold, conf_threshold : float
        Eq. 9's thresholds.
    down_ratio : int
        The head's output stride (its maps are ``image_size / down_ratio``).

    Shapes
    ------
    - see :meth:`detect`
    """

    def __init__(
        self,
        model: FrozenBackboneDetector,
        image_size: tuple[int, int],
        logit_threshold: float,
        conf_threshold: float,
        down_ratio: int,
    ) -> None:
        super().__init__()
        self.model = model
        self.image_size = image_size
        self.logit_threshold = logit_threshold
        self.conf_threshold = conf_threshold
        self.down_ratio = down_ratio

    def prepare(self, image: Any) -> Any:
        """An RGB image resized to cover the input size and centre-cropped to it (uint8).

        Parameters
        ----------
        image : ndarray of uint8
            ``(H, W, 3)``.

        Returns
        -------
        ndarray of uint8
            ``image_size + (3,)``.

        Raises
        ------
        ShapeError
            If ``image`` is not ``(H, W, 3)``.
        ArgumentTypeError
            If it is not uint8.
        """
        return self._prepare(_check_photo(image, "Detector.prepare", "image"))

    def _prepare(self, img: Any) -> Any:
        h, w = img.shape[:2]
        blank = Plane.from_unit(np.zeros((0, 3)), np.zeros(0), validate=False)
        sample: DetectionSample[Any] = DetectionSample(
            img, np.zeros((h, w, 3)), np.zeros((h, w), bool), blank
        )
        return fit_size(sample, self.image_size).image

    @torch.no_grad()
    def detect(self, images: Sequence[Any]) -> list[ImageDetections]:
        """Detect the symmetry planes of each image (one forward pass each).

        Parameters
        ----------
        images : sequence of ndarray of uint8
            RGB images ``(H, W, 3)`` of any size (see :meth:`prepare`).

        Returns
        -------
        list of ImageDetections
            One per image.

        Raises
        ------
        ShapeError, ArgumentTypeError
            If an image is not uint8 ``(H, W, 3)``.
        """
        func = "Detector.detect"
        if isinstance(images, (str, bytes, dict)) or not isinstance(images, Sequence):
            raise ArgumentTypeError(
                f"{func}: `images` must be a sequence of images; got {type(images).__name__}"
            )
        photos = [_check_photo(img, func, f"images[{i}]") for i, img in enumerate(images)]
        out = []
        dr = self.down_ratio
        self.model.eval()
        for photo in photos:
            inp = self._prepare(photo)
            x = torch.from_numpy(np.ascontiguousarray(inp)).permute(2, 0, 1).float() / 255.0
            res = self.model(x[None, None])
            pts = res["points"]
            det = extract_detections(
                res,
                pts[:, ::dr, ::dr].to(res["sdf"].dtype),
                logit_threshold=self.logit_threshold,
                conf_threshold=self.conf_threshold,
            )[0]
            logits = res["logits"][0, det.query_index].double().numpy()
            points = pts[0].double().numpy()
            conf = res["points_conf"][0].double().numpy()
            out.append(
                ImageDetections(
                    det.planes.as_numpy(),
                    det.scores.double().numpy(),
                    logits,
                    inp,
                    points,
                    conf,
                    fit_intrinsics(points, conf > 1.0),
                )
            )
        return out


def _check_photo(image: Any, func: str, name: str) -> Any:
    """An RGB uint8 image ``(H, W, 3)`` with at least one pixel, as a numpy array."""
    if isinstance(image, Tensor):
        image = image.detach().cpu().numpy()
    try:
        img = np.asarray(image)
    except (ValueError, TypeError):  # ragged nesting
        raise ShapeError(f"{func}: `{name}` must be a rectangular array") from None
    if img.dtype != np.uint8:
        raise ArgumentTypeError(f"{func}: `{name}` must be uint8 RGB; got dtype {img.dtype}")
    if img.ndim != 3 or img.shape[2] != 3 or img.shape[0] < 1 or img.shape[1] < 1:
        raise ShapeError(f"{func}: `{name}` must have shape (H, W, 3); got {img.shape}")
    return img


def _bad(path: Path, message: str) -> FileFormatError:
    return FileFormatError(f"load_detector: {str(path)!r}: {message}")


def _part(doc: Mapping[str, Any], key: str, path: Path) -> Mapping[str, Any]:
    part = doc.get(key)
    if not isinstance(part, Mapping) or not isinstance(part.get("config"), Mapping):
        raise _bad(path, f"has no `{key}` with a `config` (not a {DETECTOR_FORMAT} checkpoint)")
    return part


def _build(cls: type[nn.Module], part: Mapping[str, Any], what: str, path: Path) -> nn.Module:
    try:
        module = cls(**dict(part["config"]))
    except (TypeError, SymplaneError) as err:
        raise _bad(
            path, f"its {what} configuration does not build a {cls.__name__}: {err}"
        ) from None
    state = part.get("state_dict")
    if not isinstance(state, Mapping):
        raise _bad(path, f"has no {what} `state_dict`")
    try:
        diff = compare_state_dict(module, state)
    except ArgumentTypeError as err:
        raise _bad(path, f"its {what} `state_dict` is not a dict of tensors ({err})") from None
    if diff:
        raise _bad(
            path,
            f"its {what} weights are of another architecture than {cls.__name__}"
            f"({_config_text(part['config'])}): {diff.describe()}",
        )
    module.load_state_dict(dict(state))
    return module


def _config_text(config: Mapping[str, Any]) -> str:
    text = ", ".join(f"{k}={v!r}" for k, v in config.items())
    return text if len(text) <= 200 else text[:197] + "..."


def load_detector(path: str | Path, *, vggt_weights: str | Path | None = None) -> Detector:
    """Read a checkpoint of :func:`save_detector` into a :class:`Detector` (on the CPU).

    Parameters
    ----------
    path : str or Path
        The checkpoint.
    vggt_weights : str or Path, optional
        For a checkpoint with a VGGT backbone: the file of VGGT's weights (a state dict); it
        needs the ``vggt`` package.

    Returns
    -------
    Detector
        In ``eval()`` mode.

    Raises
    ------
    FileFormatError
        If the file is not a detector checkpoint (another format, a newer version, a missing
        part), or a part's weights do not fit the architecture its configuration builds: the
        message names the file and lists the missing, unexpected and mis-shaped tensors.
    InvalidArgumentError
        If a VGGT checkpoint is loaded without ``vggt_weights``.
    FileNotFoundError
        If ``path`` does not exist.
    ImportError
        For a VGGT backbone without the ``vggt`` package.

    Shapes
    ------
    - not applicable

    Examples
    --------
    >>> import tempfile
    >>> p = tempfile.mkdtemp() + "/x.pt"
    >>> torch.save({"config": {}, "symmetry_head": {}}, p)
    >>> load_detector(p)
    Traceback (most recent call last):
    ...
    symplane.errors.FileFormatError: load_detector: '...x.pt': has format None; expected ...
    """
    func = "load_detector"
    p = check_path(path, func)
    if not p.is_file():
        raise FileNotFoundError(f"{func}: {str(p)!r} does not exist or is not a file")
    try:
        doc = torch.load(p, map_location="cpu", weights_only=True)
    except Exception as err:  # pickle, zip and torch errors alike: not a checkpoint
        raise _bad(p, f"is not a torch checkpoint of tensors and plain values ({err})") from None
    if not isinstance(doc, Mapping):
        raise _bad(p, f"holds a {type(doc).__name__}, not a {DETECTOR_FORMAT} checkpoint")
    if doc.get("format") != DETECTOR_FORMAT:
        raise _bad(p, f"has format {doc.get('format')!r}; expected {DETECTOR_FORMAT!r}")
    version = doc.get("version")
    if not isinstance(version, int) or not 1 <= version <= DETECTOR_VERSION:
        raise _bad(p, f"has version {version!r}; this symplane reads versions <= 1")
    bpart, hpart = _part(doc, "backbone", p), _part(doc, "head", p)
    kind = bpart.get("kind")
    if kind == "tiny":
        backbone = _build(TinyVGGT, bpart, "backbone", path=p)
        aggregator: nn.Module = backbone.aggregator  # type: ignore[assignment]
        point_head: nn.Module = backbone.point_head  # type: ignore[assignment]
    elif kind == "vggt":
        if vggt_weights is None:
            raise InvalidArgumentError(
                f"{func}: {str(p)!r} has a VGGT backbone; give its weights as `vggt_weights`"
            )
        vggt = build_vggt(**dict(bpart["config"]))
        weights = check_path(vggt_weights, func, "vggt_weights")
        state = torch.load(weights, map_location="cpu", weights_only=True)
        diff = compare_state_dict(vggt, state)
        if diff.missing or diff.mismatched:
            raise FileFormatError(
                f"{func}: {str(weights)!r}: the VGGT weights do not fit the checkpoint's VGGT: "
                f"{diff.describe()}"
            )
        vggt.load_state_dict(state, strict=False)
        aggregator = vggt.aggregator  # type: ignore[assignment]
        point_head = vggt.point_head  # type: ignore[assignment]
    else:
        raise _bad(p, f"has the backbone kind {kind!r}; expected 'tiny' or 'vggt'")
    if hpart.get("kind") != "symmetry":
        raise _bad(p, f"has the head kind {hpart.get('kind')!r}; expected 'symmetry'")
    head = _build(SymmetryHead, hpart, "head", path=p)
    try:
        size = _check_size_in_patches(doc.get("image_size"), func)
        thr = doc.get("thresholds", {})
        logit = float(thr.get("logit", DEFAULT_LOGIT_THRESHOLD))
        conf = float(thr.get("conf", DEFAULT_CONF_THRESHOLD))
    except (InvalidArgumentError, TypeError, ValueError, AttributeError) as err:
        raise _bad(p, f"has a bad `image_size` or `thresholds` ({err})") from None
    model = FrozenBackboneDetector(aggregator, head, point_head=point_head)
    down = int(dict(hpart["config"]).get("down_ratio", 1))
    return Detector(model, size, logit, conf, down).eval()
