"""VGGT's own architecture at a small width (``build_vggt``), a checkpoint loaded into it.

The tests of VGGT's own code are skipped without the ``vggt`` package (it is not on PyPI). With
it: the small VGGT runs through FrozenBackboneDetector with a SymmetryHead sized by
``vggt_head_config``, its state dict saved as a checkpoint loads into a fresh build tensor for
tensor, the head's warm start from its point head reports the mis-shaped output layer by name,
and a checkpoint of another width is refused with the tensors that differ. The argument checks
of ``FrozenBackboneDetector`` and ``load_vggt_point_head`` run without it.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Any

import numpy as np
import pytest

torch = pytest.importorskip("torch")
from support.torch_heads import HEAD, SYM  # noqa: E402

# The tests of VGGT's own code need the vggt package; the argument checks of the module do not.
needs_vggt = pytest.mark.skipif(
    importlib.util.find_spec("vggt") is None, reason="needs the vggt package (not on PyPI)"
)

from symplane.errors import ArgumentTypeError, SymplaneError  # noqa: E402
from symplane.torch import (  # noqa: E402
    DPTHead,
    FrozenBackboneDetector,
    SymmetryHead,
    TinyVGGT,
    build_vggt,
    compare_state_dict,
    extract_planes,
    load_vggt_point_head,
    vggt_head_config,
)

SMALL = {
    "img_size": 56,
    "embed_dim": 64,
    "depth": 4,
    "num_heads": 4,
    "patch_embed": "conv",
    "features": 32,
    "out_channels": (16, 32, 64, 64),
}


@needs_vggt
def test_a_small_vggt_loads_a_checkpoint_and_runs(tmp_path: Path) -> None:
    torch.manual_seed(0)
    vggt = build_vggt(**SMALL)
    torch.save(vggt.state_dict(), tmp_path / "vggt.pt")
    fresh = build_vggt(**SMALL)
    state = torch.load(tmp_path / "vggt.pt", weights_only=True)
    assert not compare_state_dict(fresh, state)
    fresh.load_state_dict(state)
    for key, value in vggt.state_dict().items():
        assert torch.equal(value, fresh.state_dict()[key]), key
    cfg = vggt_head_config(embed_dim=64, depth=4, features=32, out_channels=(16, 32, 64, 64))
    head = SymmetryHead(
        **cfg,
        num_queries=2,
        embed_dim=32,
        decoder_layers=1,
        num_heads=2,
        ffn_dim=32,
        film_mlp_hidden=16,
        cls_hidden=8,
    )
    report = load_vggt_point_head(head, state)
    assert report.used
    assert any(name.startswith("scratch.output_conv2") for name, _, _ in report.mismatched)
    model = FrozenBackboneDetector(fresh.aggregator, head, point_head=fresh.point_head).eval()
    with torch.no_grad():
        out = model(torch.rand(1, 1, 3, 56, 56))
    assert tuple(out["points"].shape) == (1, 56, 56, 3)
    assert len(extract_planes(out, out["points"], logit_threshold=-100.0)) == 1


@needs_vggt
def test_another_width_is_named(tmp_path: Path) -> None:
    wide = build_vggt(**{**SMALL, "embed_dim": 128})
    diff = compare_state_dict(build_vggt(**SMALL), wide.state_dict())
    assert diff.mismatched
    assert "aggregator." in diff.describe()


def _named(err: pytest.ExceptionInfo[BaseException], name: str) -> None:
    assert isinstance(err.value, SymplaneError)
    assert f"`{name}" in str(err.value), str(err.value)


# ------------------------------------------------------------------ wrapper and weight loading
def test_frozen_detector_arguments() -> None:
    tiny = TinyVGGT(embed_dim=8, depth=2, num_heads=2, features=8)
    head = SymmetryHead(**{**SYM, **tiny.head_config()})
    for name in ("backbone", "head", "point_head"):
        kwargs: dict[str, Any] = {"backbone": tiny.aggregator, "head": head, name: {"a": 1}}
        with pytest.raises(ArgumentTypeError) as err:
            FrozenBackboneDetector(**kwargs)
        _named(err, name)
    with pytest.raises(ArgumentTypeError) as err:
        FrozenBackboneDetector(tiny.aggregator, head, autocast_dtype="x")
    _named(err, "autocast_dtype")
    model = FrozenBackboneDetector(tiny.aggregator, head, point_head=tiny.point_head)
    for mode in (None, 0, "x"):
        with pytest.raises(ArgumentTypeError) as err:
            model.train(mode)
        _named(err, "mode")
    for bad in (None, np.zeros((1, 1, 3, 28, 28)), torch.zeros(0, 1, 3, 28, 28)):
        with pytest.raises(SymplaneError) as err:
            model(bad)
        _named(err, "images")


def test_load_vggt_point_head_arguments() -> None:
    head = DPTHead(**HEAD)
    state = head.state_dict()
    for bad in (None, "abc", list(state.values())):
        with pytest.raises(ArgumentTypeError) as err:
            load_vggt_point_head(head, bad)
        _named(err, "state_dict")
    with pytest.raises(ArgumentTypeError) as err:
        load_vggt_point_head({"a": 1}, state)
    _named(err, "head")
    with pytest.raises(ArgumentTypeError) as err:
        load_vggt_point_head(head, state, prefix=0)
    _named(err, "prefix")
    assert len(load_vggt_point_head(head, state, prefix="").used) == len(state)
