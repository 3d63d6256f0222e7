"""``load_scene`` refuses a non-rigid pose or a singular K, naming the file and the view, and
never reads outside the scene folder."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from symplane.errors import FileFormatError

pytest.importorskip("trimesh")

from symplane.synthetic import load_scene, make_scene, render_views, save_scene


@pytest.fixture(scope="module")
def pristine(tmp_path_factory: pytest.TempPathFactory) -> Path:
    scene = make_scene("tower", seed=1)
    root = tmp_path_factory.mktemp("scene") / "s"
    save_scene(root, scene, render_views(scene, 2, size=16, seed=0))
    return root


@pytest.fixture
def root(pristine: Path, tmp_path: Path) -> Path:
    shutil.copytree(pristine, tmp_path / "s")
    return tmp_path / "s"


def _edit(root: Path, edit: Any) -> None:
    meta = json.loads((root / "scene.json").read_text())
    edit(meta)
    (root / "scene.json").write_text(json.dumps(meta))


@pytest.mark.parametrize(
    ("edit", "words"),
    [
        (lambda m: m["views"][1].__setitem__("cam_from_world", (2 * np.eye(4)).tolist()), "rigid"),
        (lambda m: m["views"][1]["cam_from_world"][3].__setitem__(0, 1.0), "rigid"),
        (lambda m: m["views"][1].__setitem__("K", np.zeros((3, 3)).tolist()), "`K`"),
        (lambda m: m["views"][1].__setitem__("K", np.diag([1.0, -1, 1]).tolist()), "positive"),
        (lambda m: m["views"][1].__setitem__("visible", [True]), "visible"),
        (lambda m: m["views"].append(dict(m["views"][0])), "twice"),
        (lambda m: m.__setitem__("scale", -1), "scale"),
        (lambda m: m.__setitem__("views", {"a": 1}), "views"),
    ],
)
def test_meaning_is_checked_naming_the_file_and_the_view(root: Path, edit: Any, words: str) -> None:
    _edit(root, edit)
    with pytest.raises(FileFormatError) as info:
        load_scene(root)
    msg = str(info.value)
    assert "scene.json" in msg
    assert words in msg
    if words in ("rigid", "`K`", "positive"):
        assert "`views[1]` ('view_0001')" in msg


def test_scene_json_as_a_list_or_too_deep(root: Path) -> None:
    (root / "scene.json").write_text("[1, 2]")
    with pytest.raises(FileFormatError, match="must be a JSON object"):
        load_scene(root)
    (root / "scene.json").write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(FileFormatError, match="levels deep"):
        load_scene(root)


def test_files_linked_from_outside_are_never_read(root: Path, tmp_path: Path) -> None:
    rgb = root / "rgb" / "view_0000.png"
    shutil.move(rgb, tmp_path / "elsewhere.png")
    rgb.symlink_to(tmp_path / "elsewhere.png")
    with pytest.raises(FileFormatError, match=r"view_0000\.png' leads outside"):
        load_scene(root)
    rgb.unlink()
    shutil.move(tmp_path / "elsewhere.png", root / "rgb" / "real.png")
    rgb.symlink_to(root / "rgb" / "real.png")  # a link inside the folder is fine
    assert len(load_scene(root).views) == 2
