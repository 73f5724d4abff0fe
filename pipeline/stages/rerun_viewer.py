"""Where a rerun viewer is: the address forms `--connect` takes, whether anything listens there, `--spawn`.
Shared by `replay` and `simulate`'s live view, so both take the same addresses."""
from __future__ import annotations

import re
import socket
import sys
import time
from pathlib import Path
from urllib.parse import urlsplit

from pipeline.errors import UserError

DEFAULT_VIEWER_PORT = 9876
DEFAULT_VIEWER_URL = f"rerun+http://127.0.0.1:{DEFAULT_VIEWER_PORT}/proxy"
SPAWN_WAIT_S = 10.0  # a spawned viewer takes a few seconds to listen on a busy machine


def viewer_url(address: str) -> str:
    """Accept what a user would type: a full rerun URL, HOST:PORT or a bare PORT."""
    if re.match(r"^rerun(\+https?)?://", address):
        return address
    if re.fullmatch(r"\d+", address):
        return f"rerun+http://127.0.0.1:{address}/proxy"
    if re.fullmatch(r"[\w.\-]+:\d+|\[[0-9a-fA-F:]+\]:\d+", address):
        return f"rerun+http://{address}/proxy"
    raise UserError(f"--connect {address!r}: expected rerun+http://HOST:PORT/proxy, HOST:PORT or PORT")


def not_listening(url: str, wait_s: float = 0.0) -> str | None:
    """Why nothing takes connections at the viewer's address (None when something does), found at once rather
    than after rerun's own connect retries; tried for up to `wait_s`."""
    address = urlsplit(url.replace("rerun://", "rerun+http://", 1))
    if address.port is None:
        return None
    deadline = time.monotonic() + wait_s
    while True:
        try:
            socket.create_connection((address.hostname, address.port), timeout=3).close()
            return None
        except OSError as exc:
            if time.monotonic() >= deadline:
                return f"no rerun viewer is listening there ({exc.strerror or exc})"
        time.sleep(0.2)


def spawn_viewer(rec) -> None:
    """Start a rerun viewer on the default port (rerun reuses one already there) for the recording `rec`:
    rr.spawn does nothing, but warn, without an enabled recording to spawn it for."""
    import rerun as rr
    # the venv's own `rerun`, so a viewer starts even when the venv's bin/ is not on PATH
    local = Path(sys.executable).with_name("rerun")
    rr.spawn(port=DEFAULT_VIEWER_PORT, connect=False, executable_path=str(local) if local.exists() else None,
             recording=rec)
