"""Lazy imports of optional dependencies with actionable error messages."""

from __future__ import annotations

import importlib
from types import ModuleType

__all__ = ["require", "require_torch"]

_EXTRAS = {
    "torch": "torch",
    "trimesh": "synthetic",
    "cv2": "opencv",
    "pycolmap": "colmap",
    "matplotlib": "plot",
    "sklearn": "",
}
_PIP_NAMES = {
    "cv2": "opencv-python-headless",
    "sklearn": "scikit-learn",
    # VGGT is not on PyPI: installed from a clone of its repository (facebookresearch/vggt)
    "vggt.models.aggregator": "-e <a clone of facebookresearch/vggt>",
    "vggt.heads.dpt_head": "-e <a clone of facebookresearch/vggt>",
}


def require(module: str, func: str) -> ModuleType:
    """Import ``module`` or raise :class:`ImportError` naming the extra that provides it."""
    try:
        return importlib.import_module(module)
    except ImportError as err:
        extra = _EXTRAS.get(module.split(".")[0], "")
        pip_name = _PIP_NAMES.get(module, module)
        hint = f"pip install 'symplane[{extra}]'" if extra else f"pip install {pip_name}"
        raise ImportError(
            f"{func} needs the optional dependency `{module}`, which is not installed; "
            f"install it with: {hint}"
        ) from err


def require_torch(func: str) -> ModuleType:
    """Import torch or raise an :class:`ImportError` pointing at ``symplane[torch]``."""
    return require("torch", func)
