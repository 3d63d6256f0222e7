"""The Dask engine: a cluster whose worker dies while starting is started again (or the batch
fails with one line), and a worker killed mid-scene has its scene retried, nothing lost."""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

import pytest

from symplane.annotate import _parallel

distributed = pytest.importorskip("distributed")


def test_a_cluster_that_fails_to_start_is_started_again(monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[int] = []

    class Flaky:
        def __init__(self, **kwargs: Any) -> None:
            calls.append(1)
            if len(calls) < 3:
                raise RuntimeError("Nanny failed to start.")

    fake = type("fake", (), {"LocalCluster": Flaky})
    assert isinstance(_parallel.start_local_cluster(fake, 2), Flaky)
    assert len(calls) == 3
    calls.clear()
    with pytest.raises(OSError, match=r"did not start in 2 attempts \(RuntimeError: Nanny"):
        _parallel.start_local_cluster(fake, 2, attempts=2)


def test_cli_says_one_line_when_the_cluster_never_starts(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from symplane.cli import main

    def broken(**kwargs: Any) -> Any:
        raise RuntimeError("Nanny failed to start.")

    monkeypatch.setattr(distributed, "LocalCluster", broken)
    (tmp_path / "root" / "a").mkdir(parents=True)
    (tmp_path / "root" / "a" / "x.jpg").write_bytes(b"")
    code = main(
        [
            "annotate-batch",
            str(tmp_path / "root"),
            "--out",
            str(tmp_path / "out"),
            "--engine",
            "dask",
            "--quiet",
        ]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1
    assert err == [err[0]]
    assert "did not start in 3 attempts" in err[0]
    assert "Traceback" not in err[0]


def _die_once(job: tuple[str, int]) -> int:
    """Kill the worker process the first time it runs (mid-task), then answer."""
    marker, value = job
    if not os.path.exists(marker):
        Path(marker).touch()
        os._exit(1)
    return value * 2


@pytest.mark.skipif(sys.platform == "win32", reason="kills a worker process")
def test_a_worker_killed_mid_scene_has_its_scene_retried(tmp_path: Path) -> None:
    import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the workers cannot import us
    try:
        jobs = [(str(tmp_path / "died"), 1), (str(tmp_path / "died"), 2)]
        results = dict(_parallel.run_dask(_die_once, jobs, 1, None))
    finally:
        cloudpickle.unregister_pickle_by_value(sys.modules[__name__])
    assert results == {0: 2, 1: 4}  # nothing lost: Dask ran the task again on a new worker
    assert (tmp_path / "died").exists()
