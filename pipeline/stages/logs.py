"""Opening a log for a command: an unreadable one is a one-line UserError, and what the reader recovered or
skipped is said once, as warnings, before the command goes on with what is readable."""
from __future__ import annotations

import sys

from pipeline.errors import UserError
from schemas.log import LogError, LogReader, open_log


def open_log_for(command: str, path, announce_warnings: bool = True) -> LogReader:
    try:
        log = open_log(path)
    except LogError as exc:
        raise UserError(str(exc)) from None
    if announce_warnings:
        for warning in log.warnings:
            print(f"clothsim {command}: warning: {log.path}: {warning}", file=sys.stderr)
    return log
