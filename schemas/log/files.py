"""Opening a log file for writing."""
from __future__ import annotations

import os
from pathlib import Path


def atomic_exclusive_open(path: Path, force: bool):
    """Open a new log for writing: refuse to overwrite without force. O_EXCL makes the check and the create
    one step, so two runs aimed at one path cannot both think the file was theirs."""
    flags = os.O_WRONLY | os.O_CREAT | (os.O_TRUNC if force else os.O_EXCL)
    return os.fdopen(os.open(path, flags, 0o644), "wb")
