"""Replacing a file or folder without ever losing it: every command writes under a side name of its own beside the
target (unique to the process, so two runs aimed at one path never share one), and renames it over the target
only once the output is complete. An interrupted, failed or killed run leaves the old target as it was.

A file goes over its target in one os.replace. A folder (render's PNGs, export's numbered files) is swapped with
its target in one step where Linux's renameat2(RENAME_EXCHANGE) is there, and the old one removed after; elsewhere
in two renames, the old one set aside first (a kill between them leaves it under the aside name, not lost)."""
from __future__ import annotations

import ctypes
import errno
import glob
import os
import secrets
import shutil
from pathlib import Path

from pipeline.errors import EXIT_FAILURE, UserError

_AT_FDCWD, _RENAME_EXCHANGE = -100, 2


def side_name(target: Path, tag: str = "part") -> Path:
    """`.STEM.PID-RANDOM.TAG.SUFFIX` beside `target`. The suffix stays last: USD, PIL, matplotlib and ffmpeg pick
    the format from it. The random part keeps apart two threads of a process, and a pid reused later."""
    target = Path(target)
    return target.with_name(f".{target.stem}.{os.getpid()}-{secrets.token_hex(3)}.{tag}{target.suffix}")


def side_names_of(target: Path, tag: str = "part") -> list:
    """The side names of `target` there now: runs still writing it, or killed before they finished."""
    target = Path(target)
    return sorted(target.parent.glob(f".{glob.escape(target.stem)}.*-*.{tag}{glob.escape(target.suffix)}"))


def exchange(a: Path, b: Path) -> bool:
    """Swap two existing paths in one step (renameat2 RENAME_EXCHANGE); False where the system cannot."""
    try:
        renameat2 = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return False
    if renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):  # an old kernel or a file system without it
        return False
    raise OSError(code, os.strerror(code), str(b))


def swap_folder(new: Path, target: Path) -> None:
    """Put the folder `new` at `target`, removing what was there only once `new` is in its place."""
    if target.is_dir() and not target.is_symlink() and exchange(new, target):
        shutil.rmtree(new)  # the old folder, now under the side name
        return
    if target.exists() or target.is_symlink():
        aside = side_name(target, "old")
        os.rename(target, aside)
        os.rename(new, target)
        shutil.rmtree(aside) if aside.is_dir() and not aside.is_symlink() else aside.unlink()
    else:
        os.rename(new, target)


def rename_no_replace(src: Path, dst: Path) -> bool:
    """Rename a file, but never over one that appeared at dst meanwhile (a hard link fails if dst exists);
    False if one did."""
    try:
        os.link(src, dst)
    except FileExistsError:
        return False
    except OSError:  # a file system without hard links
        if dst.exists():
            return False
        os.rename(src, dst)
        return True
    os.unlink(src)
    return True


class SideOutput:
    """`with SideOutput(target) as out:` write `out.path`, then `out.commit()`; leaving the block without a commit
    removes the side file (or folder), unless `keep` is set (a partial log, kept to be recovered)."""

    def __init__(self, target, folder: bool = False, tag: str = "part", label: str = ""):
        self.target, self.folder = Path(target), folder
        self.path = side_name(self.target, tag)
        self.label = label or str(self.target)  # how errors name the output: "--out X", "X"
        self.committed = self.keep = False

    def __enter__(self) -> "SideOutput":
        try:
            self.target.parent.mkdir(parents=True, exist_ok=True)
            if self.folder:
                self.path.mkdir()
            else:
                os.close(os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644))
        except OSError as exc:
            raise UserError(f"{self.label}: cannot write: {exc.strerror or exc}", code=EXIT_FAILURE) from None
        return self

    def commit(self, replace: bool = True) -> None:
        """Put the finished output at the target. replace=False refuses (one line) a target that exists by now."""
        if self.folder:
            if not replace and self.target.exists():
                raise UserError(f"{self.label}: already exists (use --force to replace it)")
            swap_folder(self.path, self.target)
        elif replace:
            os.replace(self.path, self.target)
        elif not rename_no_replace(self.path, self.target):
            raise UserError(f"{self.label}: already exists (use --force to replace it)")
        self.committed = True

    def discard(self) -> None:
        if self.path.is_dir() and not self.path.is_symlink():
            shutil.rmtree(self.path, ignore_errors=True)
        else:
            self.path.unlink(missing_ok=True)

    def __exit__(self, *exc) -> None:
        if not self.committed and not self.keep:
            self.discard()


def write_with(target: Path, write) -> None:
    """write(path) a whole file under a side name, then rename it over `target` (a table, a chart, a sheet)."""
    with SideOutput(target) as out:
        write(out.path)
        out.commit()


def write_bytes(target: Path, data: bytes) -> None:
    write_with(target, lambda path: path.write_bytes(data))


def write_text(target: Path, text: str) -> None:
    write_with(target, lambda path: path.write_text(text))
