"""Opening a log for a command: an unreadable one is a one-line UserError, and what the reader recovered or
skipped is said once, as warnings, before the command goes on with what is readable. A log that breaks the
contract (schemas.log.LogContentError: the topic, frame and field it names) is a one-line UserError too,
however far in it is found."""
from __future__ import annotations

import sys

from pipeline.errors import UserError
from schemas.log import LogContentError, LogError, LogReader, open_log


def open_log_for(command: str, path, announce_warnings: bool = True) -> LogReader:
    try:
        log = open_log(path)
    except LogError as exc:
        raise UserError(str(exc)) from None
    if announce_warnings:
        for warning in log.warnings:
            print(f"clothsim {command}: warning: {log.path}: {warning}", file=sys.stderr)
    return log


def verify_log(log: LogReader) -> list:
    """log.verify(): every chunk's checksum and every frame's contents; the new warnings."""
    try:
        return log.verify()
    except LogContentError as exc:
        raise UserError(str(exc)) from None


def malformed(exc: Exception) -> None:
    """Raise the one-line UserError if a frame failed to read because the log breaks the contract; return for
    damage (a corrupt chunk), which the caller may skip past."""
    if isinstance(exc, LogContentError):
        raise UserError(str(exc)) from None
