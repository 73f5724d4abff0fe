"""The `clothsim` front door: every command listed, only the chosen stage's libraries loaded."""
from __future__ import annotations

import subprocess
import sys

from pipeline.cli.main import COMMANDS

HEAVY = ("numba", "rerun", "moderngl")


def test_help_lists_every_command_with_its_line(run_cli):
    result = run_cli("--help")
    assert result.returncode == 0
    text = " ".join(result.stdout.split())
    for name, (_, help_line) in COMMANDS.items():
        assert f"{name} {' '.join(help_line.split())}" in text


def test_an_unknown_command_is_one_line_and_exit_2(run_cli):
    result = run_cli("simulat", "pinned2")
    assert result.returncode == 2
    assert "invalid choice: 'simulat'" in result.stderr.strip().splitlines()[-1]


def loaded_after(repo, *argv: str) -> set:
    """Which heavy libraries a command has imported by the time it returns."""
    code = ("import sys; from pipeline.cli.main import main; code = main(sys.argv[1:]); "
            f"print(sorted(m for m in {HEAVY!r} if m in sys.modules)); sys.exit(code)")
    result = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True, cwd=repo,
                            timeout=120)
    assert result.returncode == 0, result.stderr
    return set(eval(result.stdout.strip().splitlines()[-1]))


def test_a_command_loads_only_its_own_stage(tmp_path, repo, golden_dir):
    log = str(golden_dir / "pinned2.mcap")
    assert loaded_after(repo, "info", log) == set()
    assert loaded_after(repo, "simulate", "pinned2", "--frames", "2", "--set", "cloth.num_width_points=4",
                        "--set", "cloth.num_height_points=4", "--set", "cloth.pinned=[]", "--out",
                        str(tmp_path / "tiny.mcap"), "--quiet") == {"numba"}
