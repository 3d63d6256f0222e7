"""The strict JSON loader (``_internal.jsondoc``), the folder rule (``within``, ``inside``) and
the image headers (``_internal.images``): each refusal is a FileFormatError naming the file."""

from __future__ import annotations

import json
import os
import re
import struct
import zlib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from support.errors import raises_naming

from symplane import errors
from symplane._internal.images import image_header
from symplane._internal.io import inside, read_json, within
from symplane._internal.jsondoc import (
    ANY,
    Arr,
    Bool,
    Const,
    Int,
    Map,
    Nullable,
    Num,
    Obj,
    Str,
    load_json,
    parse_json,
)
from symplane.annotate import read_image
from symplane.annotate.export import read_annotation_json
from symplane.errors import (
    ArgumentTypeError,
    FileFormatError,
    InvalidArgumentError,
    ShapeError,
)
from symplane.synthetic import read_png, write_png


def _file(tmp_path: Path, raw: bytes, name: str = "doc.json") -> Path:
    path = tmp_path / name
    path.write_bytes(raw)
    return path


# ---------------------------------------------------------------- syntax
@pytest.mark.parametrize(
    ("raw", "words"),
    [
        (b"[" * 100_000 + b"]" * 100_000, ["100000 levels deep", "MAX_JSON_DEPTH"]),
        (b'{"a": ' + b"[" * 65 + b"]" * 65 + b"}", ["66 levels deep"]),
        (b'{"n": ' + b"7" * 4301 + b"}", ["`n`", "4301 digits"]),
        (b'{"n": -' + b"7" * 101 + b"}", ["`n`", "101 digits"]),
        (b'{"a": 1, "a": 2}', ["repeats the key 'a'"]),
        (b'{"x": {"b": 1, "b": 1}}', ["`x`", "repeats the key 'b'"]),
        (b'{"x": [1, NaN]}', ["`x[1]`", "finite"]),
        (b'{"x": Infinity}', ["`x`", "finite"]),
        (b'{"x": -Infinity}', ["`x`", "finite"]),
        (b'{"x": 1e400}', ["`x`", "inf"]),
        (b'\xef\xbb\xbf{"x": 1}', ["byte-order mark"]),
        ('{"x": 1}'.encode("utf-16"), ["UTF-16"]),
        ('{"x": 1}'.encode("utf-16-le"), ["UTF-16"]),
        ('{"x": 1}'.encode("utf-32"), ["UTF-32"]),
        (b'{"x": "\xff"}', ["UTF-8"]),
        (b'{"x": ', ["not valid JSON"]),
        (b"", ["not valid JSON"]),
    ],
)
def test_structural_faults_are_refused_naming_the_file(
    tmp_path: Path, raw: bytes, words: list[str]
) -> None:
    path = _file(tmp_path, raw)
    with pytest.raises(FileFormatError) as info:
        read_json(path, "reader")
    msg = str(info.value)
    assert msg.startswith("reader: "), msg
    assert "doc.json" in msg, msg
    for word in words:
        assert word in msg, (word, msg)


def test_strings_do_not_count_towards_the_depth(tmp_path: Path) -> None:
    text = json.dumps({"s": "[" * 1000 + '\\"{' * 100, "a": [[[1]]]})
    assert read_json(_file(tmp_path, text.encode()), "reader")["a"] == [[[1]]]


def test_sixty_four_levels_are_fine_and_the_limit_is_the_public_constant(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = _file(tmp_path, b"[" * 64 + b"]" * 64)
    value = read_json(path, "reader")
    for _ in range(63):
        assert isinstance(value, list)
        assert len(value) == 1
        value = value[0]
    assert value == []
    monkeypatch.setattr(errors, "MAX_JSON_DEPTH", 3)
    with pytest.raises(FileFormatError, match=r"64 levels deep; at most .* = 3"):
        read_json(path, "reader")


def test_size_limit_and_non_regular_files(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = _file(tmp_path, b'{"x": [1, 2, 3]}')
    monkeypatch.setattr(errors, "MAX_JSON_BYTES", 8)
    with pytest.raises(FileFormatError, match=r"16 bytes, more than .*MAX_JSON_BYTES = 8"):
        read_json(path, "reader")
    monkeypatch.undo()
    if hasattr(os, "mkfifo"):
        fifo = tmp_path / "fifo.json"
        os.mkfifo(fifo)
        with pytest.raises(FileNotFoundError, match="not a file"):
            read_json(fifo, "reader")  # never opened: opening a FIFO blocks
    with pytest.raises(FileNotFoundError, match="does not exist"):
        read_json(tmp_path / "nothing.json", "reader")


def test_parse_json_keeps_valid_documents() -> None:
    doc = {"a": [1, 2.5, -3, True, None, "x"], "b": {"c": 10**99}}
    assert parse_json(json.dumps(doc).encode(), "here") == doc


# ---------------------------------------------------------------- schemas
SCHEMA = Obj(
    {
        "name": Str(name="relative"),
        "n": Int(low=0, high=10),
        "w": Num(low=0.0, strict_low=True),
        "flag": Bool(),
    },
    {
        "kind": Str(("a", "b")),
        "frame": Const("world"),
        "maybe": Nullable(Int()),
        "rows": Arr(Arr(Num(), 2), min_length=1),
        "times": Map(Num(low=0.0)),
        "free": ANY,
    },
    header=("test-format", 2),
)
GOOD: dict[str, Any] = {"format": "test-format", "version": 2, "name": "a/b", "n": 3, "w": 0.5}
GOOD["flag"] = True


@pytest.mark.parametrize(
    ("edit", "field", "expected"),
    [
        ({"n": -5}, "n", "integer >= 0 and <= 10"),
        ({"n": 11}, "n", "integer"),
        ({"n": True}, "n", "integer"),
        ({"n": 1.0}, "n", "integer"),
        ({"n": "1"}, "n", "integer"),
        ({"w": 0}, "w", "> 0"),
        ({"w": -1}, "w", "> 0"),
        ({"w": "1"}, "w", "finite number"),
        ({"flag": "yes"}, "flag", "true or false"),
        ({"flag": 1}, "flag", "true or false"),
        ({"name": "../x"}, "name", "relative path"),
        ({"name": "/etc/x"}, "name", "relative path"),
        ({"name": "a\nb"}, "name", "relative path"),
        ({"name": ""}, "name", "relative path"),
        ({"name": 7}, "name", "a string"),
        ({"kind": "c"}, "kind", "one of 'a', 'b'"),
        ({"frame": "camera"}, "frame", "'world'"),
        ({"maybe": "x"}, "maybe", "integer"),
        ({"rows": []}, "rows", "at least 1"),
        ({"rows": [[1, 2, 3]]}, "rows[0]", "2 elements"),
        ({"rows": [[1, "x"]]}, "rows[0][1]", "finite number"),
        ({"times": {"load": -1}}, "times.load", ">= 0"),
        ({"times": [1]}, "times", "JSON object"),
        ({"version": "two"}, "version", "integer >= 1"),
    ],
)
def test_schema_faults_name_the_field(
    tmp_path: Path, edit: dict[str, Any], field: str, expected: str
) -> None:
    path = _file(tmp_path, json.dumps({**GOOD, **edit}).encode())
    with pytest.raises(FileFormatError) as info:
        load_json(path, "reader", SCHEMA)
    msg = str(info.value)
    assert f"field `{field}`" in msg, msg
    assert expected in msg, msg


def test_schema_header_missing_fields_and_extras(tmp_path: Path) -> None:
    load_json(_file(tmp_path, json.dumps({**GOOD, "later": {"x": [1]}}).encode()), "r", SCHEMA)
    for doc, words in [
        ({**GOOD, "format": "other"}, "has format 'other'"),
        ({**GOOD, "version": 3}, "has version 3; this symplane reads versions <= 2"),
        ({k: v for k, v in GOOD.items() if k != "w"}, "field `w` is missing"),
        ({**GOOD, "later": [float("nan")]}, "field `later[0]`"),
        ([GOOD], "the document must be a JSON object"),
    ]:
        with pytest.raises(FileFormatError, match=words.replace("[", r"\[")):
            load_json(_file(tmp_path, json.dumps(doc).encode()), "r", SCHEMA)


# ---------------------------------------------------------------- the folder rule
def test_within_follows_links_inside_and_refuses_links_out(tmp_path: Path) -> None:
    root = tmp_path / "root"
    (root / "sub").mkdir(parents=True)
    (root / "a.txt").write_text("a")
    (tmp_path / "secret.txt").write_text("s")
    (root / "inner").symlink_to(root / "a.txt")
    (root / "subdir").symlink_to(root / "sub")
    (root / "out").symlink_to(tmp_path / "secret.txt")
    (root / "outdir").symlink_to(tmp_path)
    assert within(root, root / "inner", "f") == root / "inner"
    assert within(root, root / "subdir" / "x", "f") == root / "subdir" / "x"
    for bad in (root / "out", root / "outdir" / "secret.txt", root / ".." / "secret.txt"):
        with pytest.raises(FileFormatError, match=r"leads outside .* \(to '.*secret"):
            within(root, bad, "f")
    # through a linked root, containment is judged on the real folders
    (tmp_path / "alias").symlink_to(root)
    assert within(tmp_path / "alias", tmp_path / "alias" / "inner", "f")
    # names read from files: lexical escapes, absolute names and links are all refused
    for name in ("../secret.txt", "/etc/passwd", "out", "outdir/secret.txt"):
        with pytest.raises(FileFormatError, match=r"model\.txt.*the name"):
            inside(root, name, "f", "model.txt")
    assert inside(root, "inner", "f", "model.txt") == root / "inner"


# ---------------------------------------------------------------- image headers
def _bmp(width: int, height: int, header: int = 40) -> bytes:
    info = struct.pack("<I", header)
    info += struct.pack("<ii", width, height) if header >= 16 else struct.pack("<HH", width, height)
    info += b"\0" * (header - len(info))
    return b"BM" + struct.pack("<IHHI", 14 + len(info) + 4, 0, 0, 14 + len(info)) + info + b"\0" * 4


def _tiff(width: int, height: int, order: str = "<", big: bool = False) -> bytes:
    mark = b"II" if order == "<" else b"MM"
    if big:
        head = mark + struct.pack(order + "HHHQ", 43, 8, 0, 16)
        entries = [struct.pack(order + "HHQQ", 256, 16, 1, width)]
        entries.append(struct.pack(order + "HHQQ", 257, 4, 1, height))
        return head + struct.pack(order + "Q", 2) + b"".join(entries) + b"\0" * 8
    entries = [struct.pack(order + "HHI", 256, 3, 1) + struct.pack(order + "HH", width, 0)]
    entries.append(struct.pack(order + "HHII", 257, 4, 1, height))
    return (
        mark
        + struct.pack(order + "HI", 42, 8)
        + struct.pack(order + "H", 2)
        + b"".join(entries)
        + b"\0" * 4
    )


def _webp(kind: bytes, width: int, height: int) -> bytes:
    if kind == b"VP8 ":
        body = b"\0\0\0" + b"\x9d\x01\x2a" + struct.pack("<HH", width, height)
    elif kind == b"VP8L":
        body = b"\x2f" + struct.pack("<I", (width - 1) | ((height - 1) << 14))
    else:
        body = b"\0" * 4 + (width - 1).to_bytes(3, "little") + (height - 1).to_bytes(3, "little")
    chunk = kind + struct.pack("<I", len(body)) + body
    return b"RIFF" + struct.pack("<I", 4 + len(chunk)) + b"WEBP" + chunk


@pytest.mark.parametrize(
    ("raw", "kind", "size"),
    [
        (_bmp(30, 20), "BMP", (20, 30)),
        (_bmp(30, -20), "BMP", (20, 30)),
        (_bmp(30, 20, 12), "BMP", (20, 30)),
        (_tiff(30, 20), "TIFF", (20, 30)),
        (_tiff(30, 20, ">"), "TIFF", (20, 30)),
        (_tiff(30, 20, big=True), "TIFF", (20, 30)),
        (_webp(b"VP8 ", 30, 20), "WebP", (20, 30)),
        (_webp(b"VP8L", 30, 20), "WebP", (20, 30)),
        (_webp(b"VP8X", 30, 20), "WebP", (20, 30)),
    ],
)
def test_image_headers_declare_their_size(raw: bytes, kind: str, size: tuple[int, int]) -> None:
    assert image_header(raw, "x") == (kind, size)


def test_image_headers_agree_with_opencv(tmp_path: Path) -> None:
    cv2 = pytest.importorskip("cv2")
    img = np.random.default_rng(0).integers(0, 255, (21, 34, 3), dtype=np.uint8)
    for ext, params in [
        (".bmp", []),
        (".tif", []),
        (".webp", []),
        (".webp", [cv2.IMWRITE_WEBP_QUALITY, 101]),
        (".jpg", []),
        (".png", []),
    ]:
        ok, buf = cv2.imencode(ext, img, params)
        assert ok
        assert image_header(buf.tobytes(), "x")[1] == (21, 34), ext


@pytest.mark.parametrize(
    ("raw", "words"),
    [
        (b"", "empty (0 bytes)"),
        (b"GIF89a\x01\x00\x01\x00", "is not a PNG, JPEG, TIFF, BMP or WebP file"),
        (b"P6\n2 2\n255\n" + b"\0" * 12, "is not a PNG"),
        (_bmp(30, 20)[:20], "truncated"),
        (_bmp(30, 20, 8), "unknown BMP header"),
        (_tiff(30, 20)[:12], "truncated"),
        (b"II*\x00" + struct.pack("<I", 8) + struct.pack("<H", 0), "no image width"),
        (b"II*\x00" + struct.pack("<I", 2**31), "truncated"),
        (_webp(b"VP8 ", 30, 20)[:24], "corrupt VP8"),
        (b"RIFF\0\0\0\0WEBPABCD", "unknown first chunk"),
    ],
)
def test_bad_image_headers(raw: bytes, words: str) -> None:
    with pytest.raises(FileFormatError, match=re.escape(words)):
        image_header(raw, "here")


BAD_PATHS = [None, 0, -1, 2.5, True, 1 + 1j, b"x.png"]


# --------------------------------------------------------------------------------- paths
@pytest.mark.parametrize("bad", BAD_PATHS)
def test_path_arguments_must_be_paths(bad: Any, tmp_path: Path) -> None:
    from symplane.annotate.export import write_json_atomic

    img = np.zeros((2, 2), np.uint8)
    raises_naming(ArgumentTypeError, "`path`", write_png, bad, img)
    raises_naming(ArgumentTypeError, "`path`", read_png, bad)
    raises_naming(ArgumentTypeError, "`path`", write_json_atomic, bad, {"a": 1})
    raises_naming(ArgumentTypeError, "`path`", read_annotation_json, bad)
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("func", ["write_png", "write_json_atomic"])
def test_empty_file_path_is_refused(func: str) -> None:
    from symplane.annotate.export import write_json_atomic

    call = {
        "write_png": lambda: write_png("", np.zeros((2, 2), np.uint8)),
        "write_json_atomic": lambda: write_json_atomic("", {"a": 1}),
    }[func]
    raises_naming(InvalidArgumentError, "`path`", call)


def test_write_png_ragged_image(tmp_path: Path) -> None:
    raises_naming(ShapeError, "`image`", write_png, tmp_path / "a.png", [[1, 2], [3]])
    assert not list(tmp_path.iterdir())


def _png_with_ihdr(path: Path, width: int, height: int, payload: bytes = b"") -> None:
    def chunk(tag: bytes, data: bytes) -> bytes:
        crc = zlib.crc32(tag + data) & 0xFFFFFFFF
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", crc)

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    idat = zlib.compress(payload or b"\0" * 1024)
    path.write_bytes(
        b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", idat) + chunk(b"IEND", b"")
    )


def test_read_png_and_read_image_refuse_images_over_the_pixel_limit(tmp_path: Path) -> None:
    bomb = tmp_path / "bomb.png"
    _png_with_ihdr(bomb, 20_000, 20_000)
    for reader in (read_png, read_image):
        with pytest.raises(FileFormatError, match=r"bomb\.png.*20000"):
            reader(bomb)
