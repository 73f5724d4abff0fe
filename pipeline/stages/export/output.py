"""Where an export is written: a temporary name beside the destination, renamed onto it at the end.

A failed, refused or interrupted export leaves nothing under the final name, and an earlier export there stays
as it was. Without --force an existing destination is refused before any work; with it, a folder is replaced
only if it holds nothing but an earlier export's files (frame_NNNNN.obj/.ply and cloth.mtl), so a mistyped
--out can never empty a folder of the user's."""
from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

from pipeline.errors import EXIT_FAILURE, UserError
from pipeline.stages.outputs import rename_no_replace, side_name, swap_folder

EXPORT_FILE = re.compile(r"frame_\d+\.(obj|ply)|cloth\.mtl")


class Output:
    def __init__(self, path: Path, folder: bool, force: bool):
        self.path, self.folder, self.force = Path(path), folder, force
        self.tmp: Path | None = None
        self._committed = False

    def __enter__(self) -> "Output":
        path = self.path
        if path.exists() or path.is_symlink():
            if not self.force:
                raise UserError(f"--out {path}: already exists (use --force to replace it)")
            if self.folder != path.is_dir():
                raise UserError(f"--out {path}: is {'a file' if self.folder else 'a folder'}; this format writes "
                                f"{'a folder of numbered files' if self.folder else 'one file'}")
            if self.folder:
                strangers = [p.name for p in path.iterdir() if not EXPORT_FILE.fullmatch(p.name)]
                if strangers:
                    raise UserError(f"--out {path}: holds files that are not an export's ({strangers[0]}, ...); "
                                    f"not replaced")
        self.tmp = side_name(path)  # unique to this process; the suffix stays last: USD picks the format from it
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            if self.folder:
                self.tmp.mkdir()
            else:
                self.tmp.open("wb").close()
        except OSError as exc:
            raise UserError(f"--out {path}: cannot write: {exc.strerror or exc}", code=EXIT_FAILURE) from None
        return self

    def commit(self) -> None:
        """Put the finished export under its name (replacing an earlier one only with --force)."""
        if self.folder and (self.force or not self.path.exists()):
            swap_folder(self.tmp, self.path)  # in one step where the system can: never a mix of two exports
        elif self.force:
            os.replace(self.tmp, self.path)
        elif self.folder or not rename_no_replace(self.tmp, self.path):
            raise UserError(f"--out {self.path}: already exists (use --force to replace it)")
        self._committed = True

    def size(self) -> tuple[int, int]:
        """(bytes, files) written."""
        files = list(self.path.iterdir()) if self.folder else [self.path]
        return sum(f.stat().st_size for f in files), len(files)

    def __exit__(self, *exc) -> None:
        if not self._committed and self.tmp is not None:
            if self.tmp.is_dir():
                shutil.rmtree(self.tmp, ignore_errors=True)
            else:
                self.tmp.unlink(missing_ok=True)

