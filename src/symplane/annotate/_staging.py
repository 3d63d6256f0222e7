"""Outputs committed only when they are complete: staging folders, then renames.

The files of one annotation (``planes.json`` and the ``--viz`` pictures) are written into
hidden staging folders next to their destinations and moved into place at the end, the
pictures first and ``planes.json`` last, so that a complete ``planes.json`` means complete
outputs. Used by ``symplane annotate`` and by :func:`~symplane.annotate.annotate_many`.

A run killed outright (``kill -9``) cannot remove its staging folders and temporary files;
:func:`remove_leftovers` removes them (by their names, which nothing else uses) before a batch
writes into the same folders again.
"""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path
from typing import TYPE_CHECKING

from .._internal.io import new_staging_folder
from ._pictures import export_scene_3d, save_plane_overlays
from .depth_io import write_depth_maps
from .export import write_annotation_json

if TYPE_CHECKING:
    from .pipeline import SceneAnnotation
    from .scene import SceneImages

__all__ = [
    "DEPTH_FOLDER",
    "commit_folder",
    "existing_ancestor",
    "is_leftover",
    "remove_leftovers",
    "staging_folder",
    "write_outputs",
]

# The names of staging folders (``.symplane-<label>-<8 hex>.tmp``) and of the temporary files
# of the atomic writes (``.<name>.<8 hex>.tmp``, symplane._internal.io): nothing else is named so.
_LEFTOVER = re.compile(r"^\.(symplane-.+-|.+\.)[0-9a-f]{8}\.tmp$")


def existing_ancestor(path: Path) -> Path:
    """``path`` or its nearest ancestor that exists (what a ``mkdir -p`` would create in)."""
    while not (path.exists() or path.is_symlink()) and path.parent != path:
        path = path.parent
    return path


def staging_folder(folder: Path, label: str) -> Path:
    """A new hidden folder for files bound for ``folder``, on the same file system.

    Moving the files into place is then a rename. Inside ``folder`` when it exists, else in
    the nearest existing folder above it. Made with :func:`os.mkdir`'s default mode, so a
    folder renamed into place gets the permissions an ordinary ``mkdir`` would have given it.
    """
    base = folder if folder.is_dir() else existing_ancestor(folder.parent)
    return new_staging_folder(base, label)


def commit_folder(staging: Path, dest: Path) -> None:
    """Move the staged files into ``dest`` (replacing same-named ones), or make it ``dest``.

    Sub-folders are merged into those of ``dest`` the same way.
    """
    if dest.is_dir():
        for p in sorted(staging.iterdir()):
            target = dest / p.name
            if p.is_dir() and not p.is_symlink() and target.is_dir():
                commit_folder(p, target)
            else:
                os.replace(p, target)
        staging.rmdir()
    else:
        dest.parent.mkdir(parents=True, exist_ok=True)
        os.replace(staging, dest)


#: The folder, next to ``planes.json``, that the depth maps of a run are written to.
DEPTH_FOLDER = "depth"


def write_outputs(
    out: Path, viz: Path | None, scene: SceneImages, annotation: SceneAnnotation
) -> Path:
    """Stage ``out`` (JSON), its depth maps and ``viz`` (pictures), then move them into place.

    The depth maps the annotation lifted with go to ``out.parent / "depth"`` (one
    ``<image name>.npy`` each), the pictures to ``viz``, and ``out`` comes last. The labels in
    ``out`` are computed with the dense depth when there is one.
    """
    staged: list[Path] = []
    dense = annotation.depth.apply(scene) if annotation.depth is not None else scene
    try:
        json_dir = staging_folder(out.parent, out.name)
        staged.append(json_dir)
        maps = DEPTH_FOLDER if annotation.depth is not None else None
        write_annotation_json(json_dir / out.name, annotation, dense, depth_folder=maps)
        if annotation.depth is not None:
            depth_dir = staging_folder(out.parent / DEPTH_FOLDER, DEPTH_FOLDER)
            staged.append(depth_dir)
            write_depth_maps(depth_dir, annotation.depth)
            commit_folder(depth_dir, out.parent / DEPTH_FOLDER)
        if viz is not None:
            viz_dir = staging_folder(viz, viz.name)
            staged.append(viz_dir)
            save_plane_overlays(scene, annotation, viz_dir)
            export_scene_3d(scene, annotation, viz_dir / "scene.glb")
            export_scene_3d(scene, annotation, viz_dir / "scene.ply")
            commit_folder(viz_dir, viz)
        out.parent.mkdir(parents=True, exist_ok=True)
        os.replace(json_dir / out.name, out)
    finally:
        for folder in staged:  # gone already where committed
            shutil.rmtree(folder, ignore_errors=True)
    return out


def is_leftover(name: str) -> bool:
    """Whether ``name`` is that of a staging folder or a temporary file of an atomic write."""
    return _LEFTOVER.match(name) is not None


def remove_leftovers(folder: Path) -> list[Path]:
    """Remove the staging folders and temporary files directly in ``folder``; return them."""
    removed: list[Path] = []
    if not folder.is_dir():
        return removed
    for p in sorted(folder.iterdir()):
        if not is_leftover(p.name):
            continue
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
        else:
            p.unlink(missing_ok=True)
        removed.append(p)
    return removed
