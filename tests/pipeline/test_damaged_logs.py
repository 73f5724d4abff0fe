"""Every stage that reads a log meets damaged input the same way: a clear one-line error (exit 2), or what
is readable with a warning that says so. Never a traceback."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

GOLDEN = Path(__file__).resolve().parents[1] / "golden"


def _damaged(kind: str, tmp_path):
    data = bytearray((GOLDEN / "pinned2.mcap").read_bytes())
    if kind == "empty":
        data = bytearray()
    elif kind == "truncated":
        data = data[: len(data) // 2]
    elif kind == "flipped":
        rng = np.random.default_rng(7)
        for i in rng.integers(len(data) // 3, len(data) - 100, 64):
            data[i] ^= 0xFF
    elif kind == "wrong-schema":
        data = bytearray((GOLDEN / "sphere.mcap").read_bytes())
        data = data.replace(b"clothsim.ClothFrame", b"clothsim.ClothFrXme")  # schema name no longer ours
    path = tmp_path / f"{kind}.mcap"
    path.write_bytes(bytes(data))
    return path


COMMANDS = {
    "info": lambda log, out: ["info", str(log)],
    "replay": lambda log, out: ["replay", str(log), "--save", str(out / "x.rrd"), "--quiet"],
    "render": lambda log, out: ["render", str(log), "--shader", "normal", "--size", "64x48", "--out", str(out),
                                "--quiet"],
    "export": lambda log, out: ["export", str(log), "--format", "obj", "--out", str(out / "obj"), "--quiet"],
}


@pytest.mark.parametrize("command", sorted(COMMANDS))
@pytest.mark.parametrize("kind", ["empty", "truncated", "flipped", "wrong-schema"])
def test_damaged_log(command, kind, tmp_path, run_cli):
    log = _damaged(kind, tmp_path)
    result = run_cli(*COMMANDS[command](log, tmp_path / "out"), timeout=120)
    assert "Traceback" not in result.stderr, result.stderr
    if kind == "wrong-schema":  # our bytes under another message's name: Foxglove could not decode it
        assert result.returncode == 2 and "/cloth/frame: schema is named 'clothsim.ClothFrXme'" in result.stderr
    if result.returncode == 0:
        said = (result.stdout + result.stderr).lower()
        assert "warning" in said or "recovered" in said or "skipped" in said, said
    else:
        assert result.returncode in (1, 2)
        assert str(log) in result.stderr and len(result.stderr.strip().splitlines()) <= 3, result.stderr
