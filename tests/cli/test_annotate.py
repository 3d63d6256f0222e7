"""The command line under attack: options checked before slow steps, outputs committed only on
success, damaged images never silent, workers that die with their parent, SIGTERM like SIGINT."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from symplane.cli import main

cv2 = pytest.importorskip("cv2")
pytest.importorskip("trimesh")


@pytest.fixture(scope="module")
def synthetic_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from symplane import synthetic as synth

    scene = synth.make_scene("hall", seed=0)
    root = tmp_path_factory.mktemp("scene") / "hall"
    synth.save_scene(root, scene, synth.render_views(scene, 6, size=(240, 320), seed=0))
    return root


@pytest.fixture
def photo_folder(tmp_path: Path) -> Path:
    """Three ordinary photos: anything slow (SfM) would run on them."""
    root = tmp_path / "photos"
    root.mkdir()
    rng = np.random.default_rng(0)
    for i in range(3):
        img = rng.integers(0, 255, (48, 64, 3), dtype=np.uint8)
        cv2.imwrite(str(root / f"img_{i}.jpg"), img)
    return root


@pytest.fixture
def no_slow_steps(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fail the test if structure from motion or matching starts."""
    from symplane.annotate import colmap

    def boom(*args: Any, **kwargs: Any) -> Any:
        raise AssertionError("a slow step ran before the options were checked")

    monkeypatch.setattr(colmap, "run_sfm", boom)


@pytest.mark.parametrize(
    ("flags", "flag"),
    [
        (["--max-size", "0"], "--max-size"),
        (["--features", "0"], "--features"),
        (["--neighbors", "-1"], "--neighbors"),
        (["--min-pairs", "0"], "--min-pairs"),
        (["--min-registered", "1"], "--min-registered"),
        (["--seed", "-1"], "--seed"),
        (["--workers", "0"], "--workers"),
    ],
)
def test_bad_options_fail_before_any_slow_step(
    photo_folder: Path,
    tmp_path: Path,
    no_slow_steps: None,
    capsys: pytest.CaptureFixture[str],
    flags: list[str],
    flag: str,
) -> None:
    out = tmp_path / "planes.json"
    code = main(["annotate", str(photo_folder), "--out", str(out), "--quiet", *flags])
    assert code == 2
    err = capsys.readouterr().err
    assert flag in err
    assert "Traceback" not in err
    assert not out.exists()


def test_unwritable_out_and_viz_that_is_a_file_fail_first(
    photo_folder: Path, tmp_path: Path, no_slow_steps: None, capsys: pytest.CaptureFixture[str]
) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    code = main(["annotate", str(photo_folder), "--out", str(blocker / "planes.json"), "--quiet"])
    assert code == 2
    assert "--out" in capsys.readouterr().err
    code = main(
        ["annotate", str(photo_folder), "--out", str(tmp_path / "p.json"), "--viz", str(blocker)]
    )
    assert code == 2
    assert "--viz" in capsys.readouterr().err
    if os.geteuid() != 0:  # root can write anywhere
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o500)
        code = main(["annotate", str(photo_folder), "--out", str(locked / "p.json"), "--quiet"])
        assert code == 2
        assert "--out" in capsys.readouterr().err


def test_failed_viz_leaves_the_previous_planes_json(
    synthetic_folder: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    from symplane.annotate import _staging

    out = tmp_path / "planes.json"
    out.write_text('{"previous": true}')
    viz = tmp_path / "viz"

    def broken(*args: Any, **kwargs: Any) -> Any:
        raise OSError("disk full")

    monkeypatch.setattr(_staging, "save_plane_overlays", broken)  # where write_outputs finds it
    code = main(
        ["annotate", str(synthetic_folder), "--out", str(out), "--viz", str(viz), "--serial"]
    )
    assert code == 1
    assert "disk full" in capsys.readouterr().err
    assert json.loads(out.read_text()) == {"previous": True}
    assert not viz.exists() or not any(viz.iterdir())
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_outputs_are_moved_into_place_only_at_the_end(
    synthetic_folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "new" / "sub" / "planes.json"  # missing folders are created, as before
    viz = tmp_path / "viz"
    viz.mkdir()
    (viz / "keep.txt").write_text("mine")
    (viz / "view_0000.png").write_bytes(b"stale")
    code = main(
        ["annotate", str(synthetic_folder), "--out", str(out), "--viz", str(viz), "--serial"]
    )
    assert code == 0, capsys.readouterr().err
    assert json.loads(out.read_text())["planes"]
    names = sorted(p.name for p in viz.iterdir())
    assert names == sorted(
        ["keep.txt", "scene.glb", "scene.ply"] + [f"view_000{i}.png" for i in range(6)]
    )
    assert (viz / "keep.txt").read_text() == "mine"
    assert (viz / "view_0000.png").read_bytes()[:4] == b"\x89PNG"
    assert list(tmp_path.rglob(".*")) == []  # no staging folder left


def test_missing_dependencies_are_named_together_before_any_slow_step(
    photo_folder: Path,
    tmp_path: Path,
    no_slow_steps: None,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    for name in ("pycolmap", "trimesh", "tqdm"):
        monkeypatch.setitem(sys.modules, name, None)  # "import name" raises ImportError
    out = tmp_path / "p.json"
    code = main(["annotate", str(photo_folder), "--out", str(out), "--viz", str(tmp_path / "v")])
    assert code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    for name in ("pycolmap", "trimesh", "tqdm"):
        assert name in err
    assert "pip install 'symplane[annotate,colmap]'" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["photos"]


def test_help_documents_the_bounds(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["annotate", "--help"])
    assert exc.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    for flag, low in [("--max-size", 16), ("--workers", 1), ("--neighbors", 0), ("--seed", 0)]:
        assert f"{flag} N" in text
        assert f"(>= {low}," in text


def test_usage_errors_are_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["annotate", "photos", "--out", "p.json", "--bogus"]) == 2
    assert main(["annotate"]) == 2
    assert main(["annotate", "photos", "--out", "p.json", "--features", "many"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 3
    assert all(line.startswith("symplane: error: ") for line in lines)
    assert "--features" in lines[2]


def test_run_sfm_removes_its_temporary_folder_when_interrupted(
    photo_folder: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import tempfile

    pycolmap = pytest.importorskip("pycolmap")
    from symplane.annotate.colmap import run_sfm

    scratch = tmp_path / "scratch"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))

    def interrupted(*args: Any, **kwargs: Any) -> Any:
        assert list(scratch.iterdir())  # the work folder exists while SfM runs
        raise KeyboardInterrupt

    monkeypatch.setattr(pycolmap, "extract_features", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_sfm(photo_folder)
    assert list(scratch.iterdir()) == []


def test_truncated_jpeg_is_an_error_naming_it(tmp_path: Path) -> None:
    from symplane.annotate import read_image
    from symplane.errors import FileFormatError

    img = np.random.default_rng(1).integers(0, 255, (64, 64, 3), dtype=np.uint8)
    ok, buf = cv2.imencode(".jpg", img)
    assert ok
    path = tmp_path / "damaged.jpg"
    path.write_bytes(buf.tobytes()[: len(buf) // 2])
    with pytest.raises(FileFormatError, match=r"damaged\.jpg"):
        read_image(path)


def _children(pid: int) -> list[int]:
    try:
        out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout
    except FileNotFoundError:
        pytest.skip("pgrep is not available")
    return [int(x) for x in out.split()]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    stat = Path(f"/proc/{pid}/stat")
    return not (stat.exists() and stat.read_text().split()[2] == "Z")


def _start(folder: Path, tmp_path: Path, *extra: str) -> subprocess.Popen[str]:
    code = "import sys; from symplane.cli import main; sys.exit(main(sys.argv[1:]))"
    out = str(tmp_path / "p.json")
    return subprocess.Popen(
        [sys.executable, "-c", code, "annotate", str(folder), "--out", out, *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_for_children(proc: subprocess.Popen[str], n: int, timeout: float = 60.0) -> list[int]:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        kids = _children(proc.pid)
        if len(kids) >= n:
            return kids
        if proc.poll() is not None:
            pytest.skip("the run finished before its workers could be observed")
        time.sleep(0.05)
    pytest.fail("the process pool never started")


@pytest.mark.skipif(sys.platform != "linux", reason="process-tree inspection uses /proc")
def test_workers_die_with_a_killed_parent(synthetic_folder: Path, tmp_path: Path) -> None:
    proc = _start(synthetic_folder, tmp_path, "--workers", "2", "--quiet")
    kids = _wait_for_children(proc, 2)
    proc.kill()
    proc.wait()
    t0 = time.monotonic()
    while any(_alive(k) for k in kids) and time.monotonic() - t0 < 5.0:
        time.sleep(0.05)
    left = [k for k in kids if _alive(k)]
    for k in left:
        os.kill(k, signal.SIGKILL)
    assert left == [], "pool workers outlived their killed parent"


@pytest.mark.skipif(sys.platform != "linux", reason="process-tree inspection uses /proc")
def test_sigterm_behaves_like_sigint(synthetic_folder: Path, tmp_path: Path) -> None:
    proc = _start(synthetic_folder, tmp_path, "--workers", "2")
    kids = _wait_for_children(proc, 2)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 128 + signal.SIGTERM  # as 130 = 128 + SIGINT for Ctrl-C
    assert "interrupted" in err
    assert "Traceback" not in err
    time.sleep(0.5)
    assert not any(_alive(k) for k in kids)
    assert not (tmp_path / "p.json").exists()
