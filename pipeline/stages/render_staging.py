"""Where `render` writes while it runs: every PNG folder, video and sheet under a side name of its own
(pipeline.stages.outputs), put in place only once the render has finished. Until then an earlier render's files
stay as they were, whether this one fails, is interrupted or is killed.

A PNG folder that holds only a render's files (frame_NNNNN.png, sheet.png, videos) is swapped with its new one in
one step, so the folder is never a mix of two renders. One that holds anything else (`--out .`) keeps those
things: the new images are renamed into it one by one and the earlier render's frames removed, each image whole
at every moment."""
from __future__ import annotations

import dataclasses
import os
import re
import shutil
from pathlib import Path

from pipeline.stages.outputs import side_name, swap_folder

RENDER_FILE = re.compile(r"frame_\d+\.png|sheet\.png|.+\.(mp4|gif)")
FRAME_FILE = re.compile(r"frame_\d+\.png")


class RenderStaging:
    """`outputs` (RenderOutputs) with every path moved to its side name; commit() puts them in place."""

    def __init__(self, outputs):
        self.final = outputs
        self.folders = {d: side_name(d) for d in dict.fromkeys(outputs.frame_dirs.values())}  # target -> side
        self.files = {}  # target -> side, for files outside every PNG folder
        self.outputs = dataclasses.replace(
            outputs, frame_dirs={s: self.folders[d] for s, d in outputs.frame_dirs.items()},
            videos={s: self._staged(p) for s, p in outputs.videos.items()},
            sheet=self._staged(outputs.sheet) if outputs.sheet is not None else None)

    def _staged(self, path: Path) -> Path:
        for target, side in self.folders.items():
            if path.parent == target:
                return side / path.name
        self.files[path] = side_name(path)
        return self.files[path]

    def final_name(self, staged: Path) -> Path:
        """Where a staged path goes."""
        for target, side in self.files.items():
            if staged == side:
                return target
        for target, side in self.folders.items():
            if staged.parent == side:
                return target / staged.name
        return staged

    def commit(self) -> None:
        """Everything that was written, in place; what was never made (no image) leaves its target alone."""
        for target, side in self.folders.items():
            if side.is_dir():
                _put_folder(side, target)
        for target, side in self.files.items():
            if side.exists():
                os.replace(side, target)

    def discard(self) -> None:
        for side in self.folders.values():
            shutil.rmtree(side, ignore_errors=True)
        for side in self.files.values():
            side.unlink(missing_ok=True)


def _put_folder(new: Path, target: Path) -> None:
    if not target.exists() or (target.is_dir() and not target.is_symlink()
                               and all(p.is_file() and RENDER_FILE.fullmatch(p.name) for p in target.iterdir())):
        swap_folder(new, target)
        return
    made = {p.name for p in new.iterdir()}  # a folder with the user's things in it: file by file
    for name in made:
        os.replace(new / name, target / name)
    for stale in target.iterdir():
        if FRAME_FILE.fullmatch(stale.name) and stale.name not in made and stale.is_file():
            stale.unlink()
    new.rmdir()
