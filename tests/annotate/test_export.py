"""``read_annotation_json`` checks meaning, not only syntax: what ``--resume`` keeps is valid."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from symplane import Plane
from symplane.annotate import Frame, PlaneAnnotation, SceneAnnotation, SceneImages
from symplane.annotate.export import read_annotation_json, write_annotation_json
from symplane.errors import FileFormatError


@pytest.fixture
def planes_json(tmp_path: Path) -> Path:
    planes = Plane(np.eye(3)[:2], [0.0, -1.5])
    none = np.zeros(0, np.int64)
    ann = SceneAnnotation(
        [PlaneAnnotation(planes[i], 10.0 - i, 3, none) for i in range(2)], [], none, 2.0, ["a"]
    )
    k = np.array([[50.0, 0, 49.5], [0, 50.0, 49.5], [0, 0, 1]])
    frame = Frame("a", k, np.eye(4), 100, 100, depth=np.full((100, 100), 2.0))
    return write_annotation_json(
        tmp_path / "planes.json", ann, SceneImages([frame], np.zeros((0, 3)))
    )


def _edit(path: Path, edit: Any) -> None:
    doc = json.loads(path.read_text())
    edit(doc)
    path.write_text(json.dumps(doc))


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda d: d.__setitem__("scale", "x"), "scale"),
        (lambda d: d.__setitem__("scale", "1"), "scale"),
        (lambda d: d.__setitem__("scale", -1), "scale"),
        (lambda d: d.__setitem__("scale", 0), "scale"),
        (lambda d: d.__setitem__("scale", float("nan")), "scale"),
        (lambda d: d.pop("scale"), "scale"),
        (lambda d: d.__setitem__("frame", "camera"), "frame"),
        (lambda d: d.pop("frame"), "frame"),
        (lambda d: d["images"][0].__setitem__("name", "../x"), "images[0].name"),
        (lambda d: d["images"][0].__setitem__("name", "/etc/x"), "images[0].name"),
        (lambda d: d["images"].append(dict(d["images"][0])), "twice"),
        (lambda d: d["images"][0].__setitem__("cam_from_world", (2 * np.eye(4)).tolist()), "rigid"),
        (lambda d: d["images"][0].__setitem__("K", np.zeros((3, 3)).tolist()), "K"),
        (lambda d: d["images"][0].__setitem__("width", 10**6), "MAX_IMAGE_PIXELS"),
        (lambda d: d["planes"][0].__setitem__("support", -1), "support"),
        (lambda d: d["planes"][0].__setitem__("n_pairs", -1), "n_pairs"),
        (lambda d: d["planes"][0].__setitem__("pairs", [["../a", "b"]]), "pairs[0][0]"),
        (lambda d: d.__setitem__("timings", {"total": -1}), "timings.total"),
        (lambda d: d.__setitem__("settings", [1]), "settings"),
    ],
)
def test_semantically_corrupt_files_are_refused(planes_json: Path, edit: Any, field: str) -> None:
    _edit(planes_json, edit)
    with pytest.raises(FileFormatError) as info:
        read_annotation_json(planes_json)
    assert "planes.json" in str(info.value)
    assert field in str(info.value)


def test_images_are_optional_and_names_may_be_relative_paths(planes_json: Path) -> None:
    _edit(planes_json, lambda d: d["images"][0].__setitem__("name", "sub/a.jpg"))
    assert read_annotation_json(planes_json)["images"][0]["name"] == "sub/a.jpg"
    _edit(planes_json, lambda d: d.pop("images"))
    assert len(read_annotation_json(planes_json)["planes"]) == 2


def test_duplicate_keys_are_refused(planes_json: Path) -> None:
    text = planes_json.read_text()
    planes_json.write_text(text.replace('"scale":', '"scale": 3.0, "scale":', 1))
    with pytest.raises(FileFormatError, match="repeats the key 'scale'"):
        read_annotation_json(planes_json)
