"""Exit statuses of ``symplane``: a malformed input file is bad input (2); Ctrl-C at any time,
during the imports of start-up too, prints one line and exits 130."""

from __future__ import annotations

import os
import py_compile
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from symplane.cli import main

ROOT = Path(__file__).resolve().parents[2]

# The console script's start, with a mark on stdout once Python itself is up: a signal after
# the mark falls in symplane's code (the launcher installs its handler first thing).
_START = (
    "import os, sys\n"
    "os.write(1, b'r')\n"
    "sys.argv = ['symplane', *sys.argv[1:]]\n"
    "import _symplane_launcher\n"
    "raise SystemExit(_symplane_launcher.main())\n"
)


@pytest.mark.parametrize("content", ["[1, 2]", "{}", '{"format": "x"', "[" * 100_000])
def test_a_malformed_scene_json_is_bad_input(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: str
) -> None:
    (tmp_path / "scene").mkdir()
    (tmp_path / "scene" / "scene.json").write_text(content)
    code = main(["annotate", str(tmp_path / "scene"), "--out", str(tmp_path / "p.json"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("symplane: error: ")
    assert err.count("\n") == 1
    assert "scene.json" in err


def interrupt_during_start_up(delay: float, argv: list[str]) -> tuple[int, str]:
    """Start the console script, SIGINT it ``delay`` s after Python is up; (status, stderr)."""
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")]),
    }
    proc = subprocess.Popen(
        [sys.executable, "-c", _START, *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env,
    )
    assert proc.stdout is not None
    assert proc.stdout.read(1) == b"r"
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    return proc.returncode, err.decode()


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
@pytest.mark.skipif(not (ROOT / "src" / "_symplane_launcher.py").is_file(), reason="no source tree")
def test_ctrl_c_during_the_imports_is_one_line_and_130(tmp_path: Path) -> None:
    argv = ["annotate", str(tmp_path / "missing"), "--out", str(tmp_path / "p.json")]
    # Compiled beforehand, as an installed module is: the signal must not fall in the
    # launcher's own compilation, before its first line (no program's code runs there).
    py_compile.compile(str(ROOT / "src" / "_symplane_launcher.py"))
    statuses = []
    for delay in (0.03, 0.1, 0.2, 0.35):
        code, err = interrupt_during_start_up(delay, argv)
        assert "Traceback" not in err, err
        assert code in (130, 2), (code, err)
        if code == 130:
            assert err == "symplane: interrupted\n"
        statuses.append(code)
    assert 130 in statuses  # at least the early ones fell in the imports
