"""``read_image`` and ``list_images`` on hostile files: empty files, decompression bombs of every
format, unknown formats, links out of the folder, FIFOs and names with newlines."""

from __future__ import annotations

import math
import os
import struct
from pathlib import Path

import numpy as np
import pytest
from support.errors import names

from symplane.annotate import AnnotationInputError, list_images, read_image, scene_from_views
from symplane.errors import FileFormatError, InvalidArgumentError

cv2 = pytest.importorskip("cv2")

IMG = np.random.default_rng(0).integers(0, 255, (20, 30, 3), dtype=np.uint8)


def _encode(ext: str, params: tuple[int, ...] = ()) -> bytes:
    ok, buf = cv2.imencode(ext, IMG[:, :, ::-1], list(params))
    assert ok
    return bytes(buf.tobytes())


def _bomb(ext: str, side: int) -> bytes:
    """A small valid file of ``ext`` whose header is rewritten to declare side x side pixels."""
    raw = bytearray(_encode(ext))
    if ext == ".bmp":
        raw[18:26] = struct.pack("<ii", side, side)
        raw[30:34] = struct.pack("<I", 1)  # BI_RLE8: a 1 KB file can declare anything
    elif ext == ".tif":
        order = "<" if raw[:2] == b"II" else ">"
        (ifd,) = struct.unpack_from(order + "I", raw, 4)
        (n,) = struct.unpack_from(order + "H", raw, ifd)
        for k in range(n):
            pos = ifd + 2 + 12 * k
            tag, kind = struct.unpack_from(order + "HH", raw, pos)
            if tag in (256, 257):
                fmt = order + ("H" if kind == 3 else "I")
                struct.pack_into(fmt, raw, pos + 8, side)
    elif ext == ".webp":
        raw = bytearray(
            b"RIFF"
            + struct.pack("<I", 22)
            + b"WEBPVP8X"
            + struct.pack("<I", 10)
            + b"\0" * 4
            + (side - 1).to_bytes(3, "little") * 2
        )
    return bytes(raw)


@pytest.mark.parametrize("ext", [".png", ".jpg", ".bmp", ".tif", ".webp"])
def test_every_format_reads(tmp_path: Path, ext: str) -> None:
    path = tmp_path / f"x{ext}"
    path.write_bytes(_encode(ext))
    out = read_image(path)
    assert out.shape == (20, 30, 3)
    if ext in (".png", ".bmp", ".tif"):
        assert np.array_equal(out, IMG)


@pytest.mark.parametrize(("ext", "side"), [(".bmp", 30000), (".tif", 40000), (".webp", 16000)])
def test_bombs_are_refused_at_their_header(tmp_path: Path, ext: str, side: int) -> None:
    path = tmp_path / f"bomb{ext}"
    path.write_bytes(_bomb(ext, side))
    assert path.stat().st_size < 4000
    with pytest.raises(FileFormatError, match=rf"bomb\{ext}.*{side}x{side}.*MAX_IMAGE_PIXELS"):
        read_image(path)


@pytest.mark.parametrize(
    ("content", "words"),
    [
        (b"", "is empty (0 bytes)"),
        (b"GIF89a" + b"\0" * 20, "is not a PNG, JPEG, TIFF, BMP or WebP file"),
        (b"\x76\x2f\x31\x01" + b"\0" * 20, "is not a PNG"),  # OpenEXR: OpenCV would decode it
    ],
)
def test_empty_and_unchecked_formats(tmp_path: Path, content: bytes, words: str) -> None:
    path = tmp_path / "x.jpg"
    path.write_bytes(content)
    with pytest.raises(FileFormatError, match=words.replace("(", r"\(").replace(")", r"\)")):
        read_image(path)


def test_links_out_of_the_folder_are_never_read(tmp_path: Path) -> None:
    photos = tmp_path / "photos"
    photos.mkdir()
    (photos / "a.png").write_bytes(_encode(".png"))
    (tmp_path / "elsewhere.png").write_bytes(_encode(".png"))
    (photos / "inner.png").symlink_to(photos / "a.png")  # inside: fine
    assert [p.name for p in list_images(photos)] == ["a.png", "inner.png"]
    assert read_image(photos / "inner.png").shape == (20, 30, 3)
    (photos / "x.png").symlink_to(tmp_path / "elsewhere.png")
    (photos / "passwd.png").symlink_to("/etc/passwd")
    for name in ("x.png", "passwd.png"):
        with pytest.raises(FileFormatError, match=rf"{name}' leads outside"):
            read_image(photos / name)
    with pytest.raises(FileFormatError, match="leads outside"):
        list_images(photos)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_fifos_are_not_images_and_are_never_opened(tmp_path: Path) -> None:
    (tmp_path / "a.png").write_bytes(_encode(".png"))
    os.mkfifo(tmp_path / "pipe.jpg")
    assert [p.name for p in list_images(tmp_path)] == ["a.png"]
    with pytest.raises(AnnotationInputError, match="not a file"):
        read_image(tmp_path / "pipe.jpg")


def test_names_with_newlines(tmp_path: Path) -> None:
    odd = tmp_path / "two\nlines.png"
    odd.write_bytes(_encode(".png"))
    assert list_images(tmp_path) == [odd]
    assert read_image(odd).shape == (20, 30, 3)
    odd.write_bytes(b"")
    with pytest.raises(FileFormatError) as info:
        read_image(odd)
    assert "\n" not in str(info.value)  # quoted: the message stays one line


def test_scene_from_views_arguments() -> None:
    class View:
        rgb = np.zeros((4, 4, 3), np.uint8)
        depth = np.full((4, 4), 2.0)
        valid = np.ones((4, 4), bool)
        K = np.eye(3)
        cam_from_world = np.eye(4)

    for kwargs, arg in [
        ({"views": "abc"}, "views"),
        ({"views": [None]}, "views"),
        ({"point_stride": None}, "point_stride"),
        ({"point_stride": math.nan}, "point_stride"),
        ({"metadata": ["a"]}, "metadata"),
        ({"reference_planes": np.eye(3)}, "reference_planes"),
    ]:
        with pytest.raises(InvalidArgumentError) as err:
            scene_from_views(**{"views": [View()], **kwargs})
        assert names(err, arg)
    assert len(scene_from_views([View()], point_stride=2)) == 1
