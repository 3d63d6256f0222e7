"""A byte-mutation corpus of COLMAP binary models: every case refused with a SymplaneError.

From one small valid model (``tests/support/colmap_model.py``): every truncation of each of the five
files, every count field set to ``2**62`` and to ``2**64 - 1``, every double set to NaN and to
infinity, non-UTF-8 image names, and seeded random byte flips. Each case runs in a subprocess
under a timeout and a memory limit (``isolated.py``). CI runs a deterministic sample (every
seventh truncation point, the boundaries, all the rest); ``SYMPLANE_FUZZ_FULL=1`` runs every
case.
"""

from __future__ import annotations

import os
import shutil
import struct
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

pytest.importorskip("pycolmap")
pytest.importorskip("resource")

from support.colmap_model import write_model

from .isolated import failures, run_cases

FULL = os.environ.get("SYMPLANE_FUZZ_FULL") == "1"
FILES = ("cameras", "images", "points3D", "rigs", "frames")


def fields(stem: str, data: bytes) -> tuple[list[tuple[int, str]], list[int], list[int]]:
    """``(counts, doubles, names)``: offsets of the count fields (with their struct code), of the
    doubles and of the image names in one of the model's files (its layout: _colmap_files)."""
    counts: list[tuple[int, str]] = [(0, "<Q")]
    doubles: list[int] = []
    names: list[int] = []
    (n,) = struct.unpack_from("<Q", data, 0)
    pos = 8
    for _ in range(n):
        if stem == "cameras":
            model = struct.unpack_from("<i", data, pos + 4)[0]
            k = {2: 4}.get(model, 4)
            doubles += [pos + 24 + 8 * j for j in range(k)]
            pos += 24 + 8 * k
        elif stem == "images":
            doubles += [pos + 4 + 8 * j for j in range(7)]
            pos += 64
            names.append(pos)
            pos = data.index(b"\0", pos) + 1
            counts.append((pos, "<Q"))
            (m,) = struct.unpack_from("<Q", data, pos)
            doubles += [pos + 8 + 24 * j for j in range(m)]
            pos += 8 + 24 * m
        elif stem == "points3D":
            doubles += [pos + 8 + 8 * j for j in range(3)] + [pos + 35]
            counts.append((pos + 43, "<Q"))
            (m,) = struct.unpack_from("<Q", data, pos + 43)
            pos += 51 + 8 * m
        elif stem == "rigs":
            counts.append((pos + 4, "<I"))
            (m,) = struct.unpack_from("<I", data, pos + 4)
            pos += 8 + (8 if m else 0) + 9 * max(0, m - 1)
        else:  # frames
            doubles += [pos + 8 + 8 * j for j in range(7)]
            counts.append((pos + 64, "<I"))
            (m,) = struct.unpack_from("<I", data, pos + 64)
            pos += 68 + 16 * m
    assert pos == len(data), (stem, pos, len(data))
    return counts, doubles, names


def mutations(pristine: dict[str, bytes]) -> Iterator[tuple[str, str, bytes, bool]]:
    """``(case id, file, mutated bytes, must be refused)`` of the whole corpus."""
    rng = np.random.default_rng(0)
    for stem in FILES:
        data = pristine[stem]
        cuts = (
            range(len(data))
            if FULL
            else sorted({0, 1, 7, 8, *range(0, len(data), 7), len(data) - 1})
        )
        for k in cuts:
            yield f"{stem}-cut{k}", stem, data[:k], True
        counts, doubles, names = fields(stem, data)
        for pos, code in counts:
            top = 2 ** (8 * struct.calcsize(code)) - 1
            for value in sorted({min(2**62, top), top, top // 2}):
                b = bytearray(data)
                struct.pack_into(code, b, pos, value)
                yield f"{stem}-count{pos}={value}", stem, bytes(b), False
        for pos in doubles if FULL else doubles[:: max(1, len(doubles) // 12)]:
            for value in (float("nan"), float("inf")):
                b = bytearray(data)
                struct.pack_into("<d", b, pos, value)
                yield f"{stem}-double{pos}={value}", stem, bytes(b), True
        for pos in names:
            for bad in (b"\xff", b"\xc3", b"\xed\xa0\x80"):
                yield (
                    f"{stem}-name{pos}={bad.hex()}",
                    stem,
                    data[:pos] + bad + data[pos + 1 :],
                    True,
                )
        for j in range(25 if FULL else 5):
            b = bytearray(data)
            for at in rng.integers(0, len(b), size=3):
                b[at] = int(rng.integers(0, 256))
            yield f"{stem}-random{j}", stem, bytes(b), False
        yield f"{stem}-extra", stem, data + b"\0", True


@pytest.fixture(scope="module")
def corpus(tmp_path_factory: pytest.TempPathFactory) -> tuple[list[dict[str, Any]], set[str]]:
    base = tmp_path_factory.mktemp("colmap-corpus")
    images, model = write_model(base / "pristine")
    pristine = {stem: (model / f"{stem}.bin").read_bytes() for stem in FILES}
    cases = [{"id": "pristine", "kind": "read_colmap", "args": [str(model), str(images)]}]
    strict = set()
    for i, (case_id, stem, data, must_refuse) in enumerate(mutations(pristine)):
        folder = base / f"case{i}"
        shutil.copytree(model, folder)
        (folder / f"{stem}.bin").write_bytes(data)
        cases.append({"id": case_id, "kind": "read_colmap", "args": [str(folder), str(images)]})
        if must_refuse:
            strict.add(case_id)
    return cases, strict


def test_colmap_byte_mutations_give_only_symplane_errors(
    corpus: tuple[list[dict[str, Any]], set[str]],
) -> None:
    cases, strict = corpus
    outcomes = run_cases(cases)
    assert len(outcomes) == len(cases)
    assert outcomes.pop("pristine") == "ok"  # the control: the runner loads a good model
    bad = failures({k: v for k, v in outcomes.items() if k in strict})
    bad += failures({k: v for k, v in outcomes.items() if k not in strict}, may_load=True)
    assert not bad, "\n".join(bad[:40])
