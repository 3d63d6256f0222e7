"""A corpus of hostile depth maps for ``read_depth_map`` and ``read_depth_folder``: each case
loads or is refused with a SymplaneError, in a subprocess under a timeout and a memory limit
(``isolated.py``), so a header that allocated before its size was checked would fail the case.

Cases, for each of the three forms (COLMAP ``.bin``, ``.npy``, 16-bit PNG in millimetres):
empty files; headers declaring far more pixels than ``MAX_IMAGE_PIXELS`` (and, in a folder,
far more than the image); malformed COLMAP headers (signs, spaces, underscores, huge digit
runs, three channels); ``.npy`` pickles, object and string dtypes, 3-D shapes and a
Fortran-order map; PNGs of another bit depth or colour type and with a chunk failing its CRC;
NaN, infinite and negative depths; every file cut at several lengths and with a byte after its
end; links out of the folder (to a map and to ``/etc/passwd``), an image name with ``..``, and
FIFOs. Truncations are sampled in CI and all cut lengths run with ``SYMPLANE_FUZZ_FULL=1``.
"""

from __future__ import annotations

import io
import os
import struct
import zlib
from typing import Any

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")
pytest.importorskip("resource")

from .isolated import failures, run_cases  # noqa: E402

FULL = os.environ.get("SYMPLANE_FUZZ_FULL") == "1"
W, H = 20, 12
DEPTH = np.random.default_rng(3).uniform(0.5, 4.0, (H, W)).astype(np.float32)


def colmap(depth: np.ndarray[Any, Any], header: bytes | None = None) -> bytes:
    h, w = depth.shape
    head = header if header is not None else f"{w}&{h}&1&".encode()
    return head + np.asarray(depth, "<f4").tobytes()


def npy(array: np.ndarray[Any, Any], *, allow_pickle: bool = False) -> bytes:
    buf = io.BytesIO()
    np.save(buf, array, allow_pickle=allow_pickle)
    return buf.getvalue()


def png16(depth_mm: np.ndarray[Any, Any]) -> bytes:
    ok, buf = cv2.imencode(".png", np.asarray(depth_mm, np.uint16))
    assert ok
    return bytes(buf.tobytes())


def _png_chunk(tag: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + tag + body + struct.pack(">I", zlib.crc32(tag + body))


def png_bomb(width: int, height: int) -> bytes:
    """A valid-CRC 16-bit gray PNG header declaring ``width`` x ``height`` and a tiny body."""
    ihdr = struct.pack(">IIBBBBB", width, height, 16, 0, 0, 0, 0)
    idat = zlib.compress(b"\0" * 64)
    return (
        b"\x89PNG\r\n\x1a\n"
        + _png_chunk(b"IHDR", ihdr)
        + _png_chunk(b"IDAT", idat)
        + _png_chunk(b"IEND", b"")
    )


def npy_bomb(shape: tuple[int, ...]) -> bytes:
    """A ``.npy`` header declaring ``shape`` (float32) and 64 bytes of data."""
    header = {"descr": "<f4", "fortran_order": False, "shape": shape}
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, header)
    return buf.getvalue() + b"\0" * 64


def controls() -> dict[str, bytes]:
    return {
        "x.jpg.bin": colmap(DEPTH),
        "x.jpg.npy": npy(DEPTH),
        "x.png": png16(np.rint(DEPTH * 1000)),
        "half.jpg.npy": npy(DEPTH[::2, ::2].copy()),
        "fortran.jpg.npy": npy(np.asfortranarray(DEPTH.astype(np.float64))),
    }


def hostile() -> dict[str, bytes]:
    out: dict[str, bytes] = {}
    for suffix in (".bin", ".npy", ".png"):
        out[f"empty.jpg{suffix}"] = b""
    big = 100_000
    out["bomb.jpg.bin"] = f"{big}&{big}&1&".encode() + b"\0" * 64
    out["bomb.jpg.npy"] = npy_bomb((big, big))
    out["bomb.jpg.png"] = png_bomb(big, big)
    # under the pixel limit, yet far more than the image: refused before the data is read
    out["large.jpg.bin"] = b"9000&9000&1&" + b"\0" * 64
    out["large.jpg.npy"] = npy_bomb((9000, 9000))
    out["large.jpg.png"] = png_bomb(9000, 9000)
    for i, head in enumerate(
        (b"-20&12&1&", b" 20&12&1&", b"2_0&12&1&", b"+20&12&1&", b"20&12&3&", b"20&12&", b"&&&")
    ):
        out[f"header{i}.jpg.bin"] = colmap(DEPTH, head)
    out["digits.jpg.bin"] = b"9" * 40 + b"&1&1&" + b"\0" * 4
    out["zero.jpg.bin"] = b"0&0&1&"
    out["pickle.jpg.npy"] = npy(np.array([{"a": 1}], dtype=object), allow_pickle=True)
    out["strings.jpg.npy"] = npy(np.array([["a"] * W] * H))
    out["cube.jpg.npy"] = npy(np.ones((H, W, 3), np.float32))
    out["complex.jpg.npy"] = npy(DEPTH.astype(np.complex64))
    out["rgb16.jpg.png"] = png16(np.ones((H, W, 3)))
    ok, gray8 = cv2.imencode(".png", np.ones((H, W), np.uint8))
    assert ok
    out["gray8.jpg.png"] = bytes(gray8.tobytes())
    crc = bytearray(png16(np.rint(DEPTH * 1000)))
    crc[40] ^= 0xFF
    out["crc.jpg.png"] = bytes(crc)
    for name, value in (("nan", np.nan), ("inf", np.inf), ("negative", -1.0), ("huge", 3e38)):
        # "huge": a valid file whose alignment (a factor of about 1000) overflows float32
        bad = DEPTH.copy() if name != "huge" else DEPTH * np.float32(1e-3)
        bad[3, 4] = value
        out[f"{name}.jpg.bin"] = colmap(bad)
        out[f"{name}.jpg.npy"] = npy(bad)
    for name, data in controls().items():
        if name.startswith("x."):
            step = 1 if FULL else max(1, len(data) // 10)
            for k in sorted({1, 8, 16, *range(0, len(data), step)}):
                out[f"cut{k}-{name}"] = data[:k]
            out[f"extra-{name}"] = data + b"\0"
    return out


def _suffix(name: str) -> str:
    return name[name.index(".jpg") + 4 :] if ".jpg." in name else ".png"


@pytest.fixture(scope="module")
def corpus(tmp_path_factory: pytest.TempPathFactory) -> list[dict[str, Any]]:
    base = tmp_path_factory.mktemp("depth-corpus")
    cases: list[dict[str, Any]] = []

    def add(name: str, content: bytes) -> None:
        # read_depth_map on the file, read_depth_folder on a folder holding it as x.jpg's map
        folder = base / f"c{len(cases)}"
        folder.mkdir()
        (folder / name).write_bytes(content)
        cases.append(
            {"id": f"map:{name!r}", "kind": "read_depth_map", "args": [str(folder / name)]}
        )
        folder = base / f"c{len(cases)}"
        folder.mkdir()
        (folder / f"x.jpg{_suffix(name)}").write_bytes(content)
        cases.append(
            {
                "id": f"folder:{name!r}",
                "kind": "read_depth_folder",
                "args": [str(folder), "x.jpg", W, H],
            }
        )

    for name, data in {**controls(), **hostile()}.items():
        add(name, data)
    # links out of the folder: to a valid map, and to /etc/passwd
    (base / "secret.npy").write_bytes(npy(DEPTH))
    for target, label in ((base / "secret.npy", "map"), ("/etc/passwd", "passwd")):
        folder = base / f"link-{label}"
        folder.mkdir()
        (folder / "x.jpg.npy").symlink_to(target)
        cases.append(
            {
                "id": f"map:link-{label}",
                "kind": "read_depth_map",
                "args": [str(folder / "x.jpg.npy")],
            }
        )
        cases.append(
            {
                "id": f"folder:link-{label}",
                "kind": "read_depth_folder",
                "args": [str(folder), "x.jpg", W, H],
            }
        )
    sub = base / "link-sub"
    sub.mkdir()
    (base / "elsewhere").mkdir()
    (base / "elsewhere" / "x.jpg.npy").write_bytes(npy(DEPTH))
    (sub / "sub").symlink_to(base / "elsewhere")
    cases.append(
        {
            "id": "folder:link-subfolder",
            "kind": "read_depth_folder",
            "args": [str(sub), "sub/x.jpg", W, H],
        }
    )
    for name in ("../secret.jpg", "/etc/passwd", "a\0b.jpg"):
        cases.append(
            {
                "id": f"folder:name-{name!r}",
                "kind": "read_depth_folder",
                "args": [str(base / "link-map"), name, W, H],
            }
        )
    if hasattr(os, "mkfifo"):
        fifo = base / "fifo"
        fifo.mkdir()
        os.mkfifo(fifo / "x.jpg.npy")
        os.mkfifo(fifo / "x.jpg.bin")
        cases.append(
            {"id": "map:fifo", "kind": "read_depth_map", "args": [str(fifo / "x.jpg.npy")]}
        )
        cases.append(
            {"id": "folder:fifo", "kind": "read_depth_folder", "args": [str(fifo), "x.jpg", W, H]}
        )
    return cases


def test_depth_corpus_gives_maps_or_symplane_errors(corpus: list[dict[str, Any]]) -> None:
    outcomes = run_cases(corpus)
    assert len(outcomes) == len(corpus)
    names = {repr(n) for n in controls()}
    controls_out = {k: v for k, v in outcomes.items() if k.split(":", 1)[1] in names}
    assert len(controls_out) == 2 * len(names)
    assert set(controls_out.values()) == {"ok"}, controls_out
    rest = {k: v for k, v in outcomes.items() if k not in controls_out}
    # a byte after a PNG's IEND or a .npy's data is ignored; a huge depth is a valid file
    lenient = {k: v for k, v in rest.items() if "'extra-x." in k or k == "map:'huge.jpg.npy'"}
    lenient.update({k: v for k, v in rest.items() if k == "map:'huge.jpg.bin'"})
    strict = {k: v for k, v in rest.items() if k not in lenient}
    assert outcomes["folder:'huge.jpg.npy'"].startswith("refused"), outcomes
    assert outcomes["folder:'extra-x.jpg.bin'"].startswith("refused"), outcomes
    bad = failures(strict) + failures(lenient, may_load=True)
    assert not bad, "\n".join(bad[:40])
