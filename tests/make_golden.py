"""`make golden`: regenerate tests/golden/*.mcap, each reference scene at 16x16 for 75 frames (through first contact).

Run it only when a physics change is intended, and say so in the commit: the golden test compares every
frame against these files (tests/pipeline/test_golden.py states the tolerance).
"""
from __future__ import annotations

import sys
from pathlib import Path

from schemas.scene import builtin_scene_names, resize_overrides

GOLDEN_DIR = Path(__file__).with_name("golden")
GOLDEN_SIZE = 16
GOLDEN_FRAMES = 75


def reduced_overrides(scene_name: str) -> list[str]:
    """--set overrides that shrink a reference scene to the golden size, its pins moved to the same corners."""
    return resize_overrides(scene_name, GOLDEN_SIZE)


def golden_command(scene_name: str, out: Path) -> list[str]:
    args = ["simulate", scene_name, "--frames", str(GOLDEN_FRAMES), "--out", str(out), "--force", "--quiet"]
    for o in reduced_overrides(scene_name):
        args += ["--set", o]
    return args


def main() -> int:
    from pipeline.cli.main import main as clothsim
    GOLDEN_DIR.mkdir(exist_ok=True)
    for name in builtin_scene_names():
        code = clothsim(golden_command(name, GOLDEN_DIR / f"{name}.mcap"))
        if code:
            return code
    return 0


if __name__ == "__main__":
    sys.exit(main())
