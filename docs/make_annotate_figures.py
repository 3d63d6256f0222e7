"""Generate the figures of ``docs/annotate.rst`` into ``docs/_static/annotate/``.

Run from the repository root: ``python docs/make_annotate_figures.py``. It renders a synthetic
"hall" scene (12 views), saves it as a scene folder in a temporary directory, runs the same
``symplane annotate`` command the tutorial shows (with ``--viz``), and keeps two of the overlays
the CLI writes, downscaled, plus the JSON. No photo from ``../shared/data`` is ever written here:
the Berlin figures of the tutorial are produced only on the reader's machine, by the commands the
page gives, when the data is present.
"""

from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path

from symplane.cli import main as cli_main
from symplane.synthetic import make_scene, render_views, save_scene

OUT = Path(__file__).resolve().parent / "_static" / "annotate"


def run() -> None:
    """Render, annotate with the CLI, keep two overlays and the JSON."""
    OUT.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        scene = make_scene("hall", seed=0)
        root = save_scene(
            Path(tmp) / "hall", scene, render_views(scene, 12, size=(240, 320), seed=0)
        )
        viz = Path(tmp) / "viz"
        code = cli_main(
            [
                "annotate",
                str(root),
                "--out",
                str(OUT / "hall_planes.json"),
                "--viz",
                str(viz),
                "--quiet",
                "--serial",
            ]
        )
        if code != 0:
            raise SystemExit(f"symplane annotate failed with exit status {code}")
        for name in ("view_0000.png", "view_0002.png"):
            shutil.copy(viz / name, OUT / f"hall_{name}")
    doc = json.loads((OUT / "hall_planes.json").read_text())
    print(f"{len(doc['planes'])} planes; figures in {OUT}")


if __name__ == "__main__":
    run()
