"""Two logs, frame by frame: `compare_logs(a, b, tolerance, frames) -> Comparison`, the one comparison behind
`clothsim compare` and the golden-log tests.

Frames are aligned by index, and their sim_time must agree. Per frame: the largest and the RMS distance between
the same vertex in the two logs, and where the largest is. Beside it, what explains a difference: the /scene
keys, solver settings and versions that differ, and how far each solver statistic drifts. Logs that cannot be
compared (different grids, no common frames, a frame that cannot be read, different frame clocks) raise a
one-line UserError (exit 2); `Comparison.within` says whether every compared frame is within the tolerance."""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from pipeline.errors import UserError
from pipeline.stages import frames
from pipeline.stages.outputs import write_with
from schemas.log import STATS_FIELDS, LogContentError

DEFAULT_TOLERANCE_M = 1e-5  # the golden logs' tolerance: float32 positions hold ~1e-7 m at this scale
TIME_TOLERANCE_S = 1e-9  # sim_time is logged in float64 as frame / fps
DRIFT_FIELDS = tuple(f for f in STATS_FIELDS if f != "wall_time")  # wall time is the machine's, not the run's


@dataclass
class FrameDistance:
    frame: int
    sim_time: float
    max: float  # metres, the largest distance between a vertex in A and the same vertex in B
    rms: float  # metres, over every vertex
    vertex: int  # where the largest is (index y * num_width_points + x)


@dataclass
class StatDrift:
    field: str
    largest: float  # max over the compared frames of |B - A|
    frame: int  # where it is
    a: float  # the two values there
    b: float


@dataclass
class Comparison:
    a: str
    b: str
    tolerance: float
    grid: tuple  # (num_width_points, num_height_points)
    frame_counts: tuple  # frames each log holds
    frames: list = field(default_factory=list)  # FrameDistance of each compared frame, in order
    scene_differences: list = field(default_factory=list)  # (key path, A's value, B's value) from /scene
    solver_differences: list = field(default_factory=list)  # the same for the solver settings
    version_differences: list = field(default_factory=list)  # clothsim, numpy, numba
    stats_drift: list = field(default_factory=list)  # StatDrift per solver statistic
    wall_time_median: tuple = (math.nan, math.nan)  # seconds per frame, A and B

    @property
    def first_beyond(self) -> FrameDistance | None:
        return next((f for f in self.frames if f.max > self.tolerance), None)

    @property
    def worst(self) -> FrameDistance:
        return max(self.frames, key=lambda f: f.max)

    @property
    def within(self) -> bool:
        return self.first_beyond is None

    def vertex_name(self, vertex: int) -> str:
        y, x = divmod(vertex, self.grid[0])
        return f"vertex {vertex} (x={x}, y={y})"

    def verdict(self) -> str:
        """One line: the first frame beyond the tolerance and its vertex, or that every frame is within it."""
        worst, span = self.worst, f"frames {self.frames[0].frame}..{self.frames[-1].frame}"
        largest = f"the largest difference is {worst.max:.3g} m at frame {worst.frame}, " \
                  f"{self.vertex_name(worst.vertex)}" if worst.max > 0 else "every vertex is where it is in A"
        first = self.first_beyond
        if first is None:
            return f"every compared frame ({span}) is within {self.tolerance:g} m; {largest}"
        return (f"frame {first.frame}, {self.vertex_name(first.vertex)} is {first.max:.3g} m off "
                f"(tolerance {self.tolerance:g} m), the first of {span} beyond it; {largest}")

    def to_dict(self) -> dict:
        d = asdict(self)
        first = self.first_beyond
        d.update(within=self.within, first_beyond=None if first is None else asdict(first),
                 worst=asdict(self.worst), verdict=self.verdict())
        for key in ("scene_differences", "solver_differences", "version_differences"):
            d[key] = [{"key": k, "a": va, "b": vb} for k, va, vb in d[key]]
        return d


def flatten(node, prefix: str = "") -> dict:
    """{"cloth": {"ks": 5}, "sphere": [{"radius": 1}]} -> {"cloth.ks": 5, "sphere[0].radius": 1}"""
    if isinstance(node, dict):
        out = {}
        for key, value in node.items():
            out.update(flatten(value, f"{prefix}.{key}" if prefix else str(key)))
        return out
    if isinstance(node, list) and node and all(isinstance(v, dict) for v in node):
        out = {}
        for i, value in enumerate(node):
            out.update(flatten(value, f"{prefix}[{i}]"))
        return out
    return {prefix: node}


def differences(a: dict, b: dict) -> list:
    """(key path, A's value, B's value) for every key that differs or is in one only (None there)."""
    fa, fb = flatten(a), flatten(b)
    return [(k, fa.get(k), fb.get(k)) for k in sorted(set(fa) | set(fb)) if fa.get(k) != fb.get(k)]


def select_frames(spec: str | None, count: int) -> range:
    """--frames over the common frames (pipeline.stages.frames)."""
    return frames.select_frames(spec, count, f"the {count} common frames")


def _read(log, index: int):
    try:
        return log.frame(index), log.stats(index)
    except LogContentError as exc:
        raise UserError(str(exc)) from None
    except Exception as exc:  # LogError, or a corrupt chunk surfacing as zstd, protobuf or numpy errors
        detail = (str(exc).splitlines() or [""])[0]
        if str(log.path) in detail:
            raise UserError(f"cannot compare: {detail}") from None
        raise UserError(f"cannot compare: {log.path}: frame {index} is unreadable ({exc.__class__.__name__}"
                        + (f": {detail}" if detail else "") + ")") from None


def check_comparable(a, b) -> int:
    """The number of common frames; a UserError when the logs cannot be compared vertex by vertex."""
    ga = (a.topology.num_width_points, a.topology.num_height_points)
    gb = (b.topology.num_width_points, b.topology.num_height_points)
    if ga != gb:
        raise UserError(f"cannot compare: {a.path} has a {ga[0]}x{ga[1]} cloth and {b.path} a {gb[0]}x{gb[1]} one "
                        f"(different grids)")
    common = min(a.frame_count, b.frame_count)
    if common == 0:
        empty = a.path if a.frame_count == 0 else b.path
        raise UserError(f"cannot compare: {empty} holds no frames, so the logs have no common frame")
    return common


def compare_logs(a, b, tolerance: float = DEFAULT_TOLERANCE_M, frames: range | None = None,
                 on_frame: Callable | None = None) -> Comparison:
    """Compare two open logs (schemas.log.LogReader) over `frames` (default every common frame).
    on_frame(frame_a, frame_b, distances) is called after each compared frame, distances being per vertex."""
    if not (math.isfinite(tolerance) and tolerance >= 0):
        raise UserError(f"--tolerance: must be a distance >= 0 in metres, got {tolerance!r}")
    common = check_comparable(a, b)
    chosen = range(common) if frames is None else frames
    result = Comparison(str(a.path), str(b.path), float(tolerance),
                        (a.topology.num_width_points, a.topology.num_height_points), (a.frame_count, b.frame_count),
                        scene_differences=differences(a.scene, b.scene),
                        solver_differences=differences(a.solver, b.solver),
                        version_differences=differences(a.versions, b.versions))
    stats = {f: np.zeros((len(chosen), 2)) for f in STATS_FIELDS}
    for row, index in enumerate(chosen):
        (fa, sa), (fb, sb) = _read(a, index), _read(b, index)
        if abs(fa.sim_time - fb.sim_time) > TIME_TOLERANCE_S:
            raise UserError(f"cannot compare: frame {index} is at sim_time {fa.sim_time:.9g} s in {a.path} but "
                            f"{fb.sim_time:.9g} s in {b.path} (different frame rates)")
        distance = np.linalg.norm(fa.positions.astype(np.float64) - fb.positions, axis=1)
        vertex = int(distance.argmax())
        result.frames.append(FrameDistance(index, fa.sim_time, float(distance[vertex]),
                                           float(np.sqrt(np.mean(distance ** 2))), vertex))
        for name in STATS_FIELDS:
            stats[name][row] = sa[name], sb[name]
        if on_frame is not None:
            on_frame(fa, fb, distance)
    for name in DRIFT_FIELDS:
        gap = np.abs(stats[name][:, 1] - stats[name][:, 0])
        row = int(gap.argmax())
        result.stats_drift.append(StatDrift(name, float(gap[row]), chosen[row], float(stats[name][row, 0]),
                                            float(stats[name][row, 1])))
    result.wall_time_median = tuple(float(v) for v in np.median(stats["wall_time"], axis=0))
    return result


def plot_comparison(comparison: Comparison, path: Path) -> None:
    """Max and RMS distance against frame on a log scale, the tolerance drawn, the first frame beyond it marked.
    Zero distances (identical frames) sit on the chart's floor."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    frames = [f.frame for f in comparison.frames]
    maxima, rms = np.array([f.max for f in comparison.frames]), np.array([f.rms for f in comparison.frames])
    positive = np.concatenate([maxima[maxima > 0], rms[rms > 0]])
    floor = min(positive.min() if positive.size else comparison.tolerance or 1e-9,
                comparison.tolerance or np.inf) / 10
    fig, ax = plt.subplots(figsize=(8, 4.5))
    ax.plot(frames, np.maximum(maxima, floor), "-", color="tab:red", lw=1.5, label="max vertex distance")
    ax.plot(frames, np.maximum(rms, floor), "-", color="tab:blue", lw=1.2, label="RMS vertex distance")
    if comparison.tolerance > 0:
        ax.axhline(comparison.tolerance, color="k", ls="--", lw=1, label=f"tolerance {comparison.tolerance:g} m")
    first = comparison.first_beyond
    if first is not None:
        ax.axvline(first.frame, color="tab:red", ls=":", lw=1, label=f"first beyond: frame {first.frame}")
    if not positive.size:
        ax.text(0.5, 0.5, "identical: every distance is 0", transform=ax.transAxes, ha="center")
    ax.set_yscale("log")
    ax.set_ylim(bottom=floor / 2)
    ax.set_xlabel("frame")
    ax.set_ylabel("distance between the same vertex in A and B (m)")
    ax.set_title(f"A {Path(comparison.a).name}  vs  B {Path(comparison.b).name}", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    write_with(path, lambda side: fig.savefig(side, dpi=110))
    plt.close(fig)
