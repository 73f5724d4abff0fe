"""README.md, followed top to bottom: its fenced shell and Python blocks run in order, in one shell, in a copy of
the checkout, as a newcomer pastes them, so that the page cannot go stale.

A block is marked by an HTML comment on the line before it:
    <!-- readme-test: file NAME -->     the block is the content of the file NAME, written at that point;
    <!-- readme-test: skip REASON -->   the block is not run (it opens a viewer, needs Blender, ...).
Every other ```sh and ```python block runs, and the test fails at the first command that fails. The copy
gets a `.venv` whose bin/ is this interpreter's (and `make venv` finds it installed), so the page's
`make venv` and `source .venv/bin/activate` run too. Make's DEMO_SECONDS and SIZE come from the environment
(`?=` in the Makefile), shortened here so that the make targets stay quick."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
README = REPO / "README.md"
FENCE = re.compile(r"^(?P<indent> *)```(?P<lang>[\w-]*)\n(?P<body>.*?)^(?P=indent)```[ ]*$", re.M | re.S)
MARK = re.compile(r"<!-- readme-test: (?P<kind>skip|file) (?P<arg>.+?) -->")
SHELL, PYTHON = {"sh", "bash", "shell"}, {"python"}
# what the page says these commands write (sections 3-6), checked after they ran
PROMISED = ["out/logs/pinned2.mcap", "out/logs/pinned2.rrd", "out/renders/pinned2/phong/frame_00000.png",
            "out/renders/pinned2.mp4", "out/renders/my_scene/phong/frame_00135.png", "out/logs/stiff.mcap",
            "out/logs/sphere.usdc", "out/logs/sphere_obj/frame_00080.obj", "out/logs/sphere.foxglove.mcap",
            "out/diff.png", "out/sweeps/pinned2/sheet.png", "out/sweeps/pinned2/results.csv",
            "out/study/mine/results.csv", "out/study/mine/error_vs_cost.png", "out/logs/plane.rrd",
            "out/renders/plane/texture.mp4", "out/sheets/plane.png", "out/logs/table.mcap",
            "out/renders/table/texture/frame_00090.png", "out/logs/big_table.mcap", "out/logs/flag.mcap",
            "out/sweeps/flag/sheet.png", "out/sweeps/flag/results.csv"]


def readme_blocks(text: str) -> list:
    """(line, lang, body, mark) of every fenced block, mark = (kind, arg) or None, bodies dedented."""
    blocks = []
    for match in FENCE.finditer(text):
        line = text.count("\n", 0, match.start()) + 1
        before = text[:match.start()].rstrip("\n").rsplit("\n", 1)[-1]
        mark = MARK.search(before)
        blocks.append((line, match["lang"], textwrap.dedent(match["body"]),
                       (mark["kind"], mark["arg"]) if mark else None))
    return blocks


def script_of(blocks) -> tuple[str, list]:
    """The bash script the page adds up to, and the (line, reason) of each block it leaves out."""
    parts, skipped = ["set -eo pipefail", "PS4='+ [$SECONDS s] '"], []
    for line, lang, body, mark in blocks:
        if mark and mark[0] == "skip":
            skipped.append((line, mark[1]))
            continue
        if mark and mark[0] == "file":
            parts.append(f"cat > {mark[1]} <<'README_FILE'\n{body}README_FILE")
        elif lang in SHELL:
            parts.append(f"echo '--- README.md line {line}' >&2\nset -x\n{body}set +x")
        elif lang in PYTHON:
            parts.append(f"echo '--- README.md line {line}' >&2\npython - <<'README_PY'\n{body}README_PY")
    return "\n".join(parts) + "\n", skipped


def test_every_command_block_is_run_or_skipped_with_a_reason():
    """No command hides in an unmarked block of another language; every mark is one the runner knows."""
    blocks = readme_blocks(README.read_text())
    assert len(blocks) > 20
    for line, lang, body, mark in blocks:
        if mark is None and lang not in SHELL | PYTHON:
            first = body.split()[0] if body.split() else ""
            assert first not in {"clothsim", "make", "python", "source", "rerun"}, f"README.md:{line}: {lang!r}"
        if mark and mark[0] == "skip":
            assert len(mark[1].split()) >= 2, f"README.md:{line}: say why it is skipped"
    text = README.read_text()
    assert text.count("readme-test:") == sum(1 for b in blocks if b[3]), "a mark that is not before a block"


def _checkout_copy(target: Path) -> Path:
    """The files a clone has (tracked and new, not ignored), with their times, and a .venv of this Python."""
    listed = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=REPO, capture_output=True,
                            text=True)
    names = listed.stdout.split("\n") if listed.returncode == 0 else []
    if not names:  # not a git checkout: everything but what a clone would not have
        names = [str(p.relative_to(REPO)) for p in REPO.rglob("*") if p.is_file()
                 and not {".venv", "out", ".git", "__pycache__"} & set(p.relative_to(REPO).parts)]
    for name in filter(None, names):
        source = REPO / name
        if source.is_file():
            (target / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, target / name)
    venv = target / ".venv"
    venv.mkdir()
    (venv / "bin").symlink_to(Path(sys.executable).parent)
    (venv / ".installed").touch()  # after pyproject.toml's time: `make venv` has nothing to do
    return target


@pytest.mark.slow
def test_the_readme_runs_top_to_bottom_from_a_fresh_copy(tmp_path):
    script, skipped = script_of(readme_blocks(README.read_text()))
    copy = _checkout_copy(tmp_path / "clothsim")
    (tmp_path / "readme.sh").write_text(script)
    env = {**os.environ, "DEMO_SECONDS": "0.5", "SIZE": "320x240"}
    env.pop("VIRTUAL_ENV", None)
    env["PATH"] = os.pathsep.join(p for p in env.get("PATH", "").split(os.pathsep)
                                  if Path(p).resolve() != Path(sys.executable).parent.resolve())
    result = subprocess.run(["bash", str(tmp_path / "readme.sh")], cwd=copy, capture_output=True, text=True,
                            env=env, timeout=1200)
    assert result.returncode == 0, result.stderr[-6000:]
    missing = [p for p in PROMISED if not (copy / p).is_file()]
    assert not missing, missing
    assert [reason for _, reason in skipped] == ["opens a viewer window", "opens a viewer window",
                                                 "needs a viewer listening", "opens a viewer window",
                                                 "needs a viewer listening",
                                                 "the same targets as above for all nine scenes: a few minutes",
                                                 "needs Blender"], skipped
