"""Where `simulate` writes its log, so that no run ever loses an earlier one.

- A new log is written in place, created exclusively (O_EXCL): of two runs aimed at one new path exactly one
  owns it, and `replay --follow LOG` can follow it from the start.
- Replacing one (--force over an existing file) writes a side name of the run's own beside it (outputs.side_name)
  and renames it over the target only when the run is complete. An interrupted, diverged or killed run leaves
  the old log as it was and its own log under the side name, which `info` reads (a killed run's as recovered).
- Without --force an existing log is refused, as is one that appears while the run starts.

Two --force runs racing for one path each write a whole log of their own; the last to finish renames it into
place (os.replace is atomic), so the log left is always one whole run's. A run that wrote a new log in place
while another replaced it says so: its own log then has no name."""
from __future__ import annotations

import os
from pathlib import Path

from pipeline.errors import EXIT_FAILURE, UserError
from pipeline.stages.outputs import side_name
from pipeline.stages.simulate import COMPLETE


class LogTarget:
    def __init__(self, path: Path, force: bool):
        self.path = Path(path)
        if self.path.is_dir():
            raise UserError(f"{self.path}: is a directory")
        if self.path.exists() and not force:
            raise UserError(f"{self.path}: already exists (use --force to overwrite)")
        self.writing, self.replacing = self.path, False  # where the frames go; writing beside the target?
        self.size_bytes = 0
        self.result_path: Path | None = None  # where this run's log is once finished, None if it has no name
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            try:
                fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
            except FileExistsError:
                if not force:
                    raise UserError(f"{self.path}: already exists (use --force to overwrite)") from None
                self.writing, self.replacing = side_name(self.path), True
                fd = os.open(self.writing, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except OSError as exc:
            raise UserError(f"{self.path}: cannot write: {exc.strerror or exc}", code=EXIT_FAILURE) from None
        self.stream = os.fdopen(fd, "wb")

    def finish(self, status: str) -> str:
        """Close the finished log and put it in place when the run is complete; a line to say, or ""."""
        self.stream.flush()
        own = os.fstat(self.stream.fileno())
        self.size_bytes = own.st_size
        self.stream.close()
        if not self.replacing:
            try:
                taken = os.stat(self.path).st_ino != own.st_ino
            except FileNotFoundError:
                taken = True
            self.result_path = None if taken else self.path
            return (f"warning: {self.path} was replaced by another run's log while this one was written; this "
                    f"run's log is lost") if taken else ""
        if status != COMPLETE:
            self.result_path = self.writing
            return f"{self.path} is left as it was; this run's {status} log is {self.writing}"
        os.replace(self.writing, self.path)
        self.result_path = self.path
        return ""

    def abandon(self) -> None:
        """After a write error: close, and remove a side file (the old log stays; a full disk gets its space)."""
        try:
            self.stream.close()
        except OSError:
            pass
        if self.replacing:
            self.writing.unlink(missing_ok=True)
