"""An image corpus for ``read_image`` and ``list_images``: each case gives an image or a
SymplaneError, in a subprocess under a timeout and a memory limit (``isolated.py``), so that a
decompression bomb that allocated before its check would fail the case.

Cases: empty files of every suffix; bombs (BMP with RLE and with a core header, TIFF in both
byte orders and BigTIFF, WebP in its three kinds, PNG, JPEG) declaring far more than
``MAX_IMAGE_PIXELS``; every format cut at several lengths; formats OpenCV would decode but
whose size is not checked (GIF, PPM, OpenEXR, Radiance HDR, Photoshop); links out of the
folder; FIFOs; names with newlines. Truncations are sampled in CI and all cut lengths run
with ``SYMPLANE_FUZZ_FULL=1``.
"""

from __future__ import annotations

import os
import struct
from typing import Any

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")
pytest.importorskip("resource")

from .isolated import failures, run_cases  # noqa: E402

FULL = os.environ.get("SYMPLANE_FUZZ_FULL") == "1"
SUFFIXES = (".jpg", ".jpeg", ".png", ".tif", ".tiff", ".bmp", ".webp")
IMG = np.random.default_rng(1).integers(0, 255, (24, 40, 3), dtype=np.uint8)


def encoded(ext: str, params: tuple[int, ...] = ()) -> bytes:
    ok, buf = cv2.imencode(ext, IMG, list(params))
    assert ok
    return bytes(buf.tobytes())


def bombs() -> dict[str, bytes]:
    """Small files whose headers declare far more pixels than the limit."""
    out: dict[str, bytes] = {}
    bmp = bytearray(encoded(".bmp"))
    bmp[18:26] = struct.pack("<ii", 30000, 30000)
    bmp[30:34] = struct.pack("<I", 1)  # RLE8
    out["rle.bmp"] = bytes(bmp[:1024])
    core = (
        b"BM" + struct.pack("<IHHI", 40, 0, 0, 26) + struct.pack("<IHHHH", 12, 65535, 65535, 1, 24)
    )
    out["core.bmp"] = core + b"\0" * 16
    for order, mark in (("<", b"II"), (">", b"MM")):
        entries = struct.pack(order + "HHII", 256, 4, 1, 40000) + struct.pack(
            order + "HHII", 257, 4, 1, 40000
        )
        out[f"{mark.decode()}.tif"] = (
            mark
            + struct.pack(order + "HI", 42, 8)
            + struct.pack(order + "H", 2)
            + entries
            + b"\0" * 64
        )
    big = b"II" + struct.pack("<HHHQ", 43, 8, 0, 16) + struct.pack("<Q", 2)
    big += struct.pack("<HHQQ", 256, 16, 1, 10**6) + struct.pack("<HHQQ", 257, 16, 1, 10**6)
    out["big.tif"] = big + b"\0" * 64

    def riff(chunk: bytes, body: bytes) -> bytes:
        c = chunk + struct.pack("<I", len(body)) + body
        return b"RIFF" + struct.pack("<I", 4 + len(c)) + b"WEBP" + c

    out["vp8x.webp"] = riff(b"VP8X", b"\0" * 4 + (16383).to_bytes(3, "little") * 2)
    out["vp8l.webp"] = riff(b"VP8L", b"\x2f" + struct.pack("<I", 16383 | (16383 << 14)) + b"\0" * 8)
    out["vp8.webp"] = riff(
        b"VP8 ", b"\0\0\0\x9d\x01\x2a" + struct.pack("<HH", 16383, 16383) + b"\0" * 8
    )
    png = bytearray(encoded(".png"))
    png[16:24] = struct.pack(">II", 20000, 20000)  # the CRC no longer matches: refused either way
    out["ihdr.png"] = bytes(png)
    jpg = bytearray(encoded(".jpg"))
    sof = jpg.index(b"\xff\xc0")
    jpg[sof + 5 : sof + 9] = struct.pack(">HH", 60000, 60000)
    out["sof.jpg"] = bytes(jpg)
    return out


def unchecked() -> dict[str, bytes]:
    """Formats OpenCV decodes whose size symplane does not read: refused."""
    return {
        "gif.png": b"GIF89a\x02\x00\x02\x00\x00\x00\x00;",
        "ppm.jpg": b"P6\n2 2\n255\n" + b"\0" * 12,
        "exr.tif": b"\x76\x2f\x31\x01" + b"\0" * 64,
        "hdr.bmp": b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 2 +X 2\n" + b"\0" * 16,
        "psd.webp": b"8BPS\x00\x01" + b"\0" * 64,
    }


@pytest.fixture(scope="module")
def corpus(tmp_path_factory: pytest.TempPathFactory) -> list[dict[str, Any]]:
    base = tmp_path_factory.mktemp("image-corpus")
    cases: list[dict[str, Any]] = []

    def add(name: str, content: bytes, kind: str = "read_image") -> None:
        folder = base / f"c{len(cases)}"
        folder.mkdir()
        (folder / name).write_bytes(content)
        target = folder if kind == "list_images" else folder / name
        cases.append({"id": f"{kind}:{name!r}", "kind": kind, "args": [str(target)]})

    for ext in SUFFIXES:
        add(f"empty{ext}", b"")
    for name, content in {**bombs(), **unchecked()}.items():
        add(name, content)
        add(name, content, "list_images")
    formats = {
        "x.png": encoded(".png"),
        "x.jpg": encoded(".jpg"),
        "x.bmp": encoded(".bmp"),
        "x.tif": encoded(".tif"),
        "lossy.webp": encoded(".webp"),
        "lossless.webp": encoded(".webp", (cv2.IMWRITE_WEBP_QUALITY, 101)),
    }
    for name, data in formats.items():
        add(name, data)  # the controls: they load
        step = 1 if FULL else max(1, len(data) // 12)
        for k in sorted({1, 2, 8, 16, 30, *range(0, len(data), step)}):
            add(f"cut{k}-{name}", data[:k])
    # a link out of the folder, by read_image and by list_images
    (base / "secret.png").write_bytes(encoded(".png"))
    for kind in ("read_image", "list_images"):
        folder = base / f"link-{kind}"
        folder.mkdir()
        (folder / "x.png").symlink_to(base / "secret.png")
        (folder / "passwd.png").symlink_to("/etc/passwd")
        target = folder if kind == "list_images" else folder / "x.png"
        cases.append({"id": f"{kind}:link-out", "kind": kind, "args": [str(target)]})
    cases.append(
        {
            "id": "read_image:passwd",
            "kind": "read_image",
            "args": [str(base / "link-read_image" / "passwd.png")],
        }
    )
    if hasattr(os, "mkfifo"):
        fifo = base / "fifo"
        fifo.mkdir()
        os.mkfifo(fifo / "pipe.jpg")
        cases.append(
            {"id": "read_image:fifo", "kind": "read_image", "args": [str(fifo / "pipe.jpg")]}
        )
        cases.append({"id": "list_images:fifo", "kind": "list_images", "args": [str(fifo)]})
    add("two\nlines.png", encoded(".png"), "list_images")
    add("three\nline\ns.jpg", b"", "read_image")
    return cases


CONTROLS = ("x.png", "x.jpg", "x.bmp", "x.tif", "lossy.webp", "lossless.webp", "two\nlines.png")


def test_image_corpus_gives_images_or_symplane_errors(corpus: list[dict[str, Any]]) -> None:
    outcomes = run_cases(corpus)
    assert len(outcomes) == len(corpus)
    controls = {k: v for k, v in outcomes.items() if k.split(":", 1)[1] in map(repr, CONTROLS)}
    assert set(controls.values()) == {"ok"}, controls
    rest = {k: v for k, v in outcomes.items() if k not in controls}
    truncated = {k: v for k, v in rest.items() if "cut" in k}
    bad = failures({k: v for k, v in rest.items() if k not in truncated})
    # a truncated file may still hold a whole image (a cut in trailing metadata): load or refuse
    bad += failures(truncated, may_load=True)
    assert not bad, "\n".join(bad[:40])
