"""Stage 1: a scene becomes a log. `run_to_log` is the one loop scene -> Model -> Simulator.frames -> LogWriter,
used by `clothsim simulate`, a sweep's tasks, the study (with no log) and the benchmarks.

What to do with the file (exclusive open, a .part renamed at the end), with Ctrl-C and with the outcome is the
caller's: the loop only asks `stop()` after every frame and says how the run ended."""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

from pipeline.errors import UserError
from pipeline.version import clothsim_version
from schemas.log import POSES_KEY
from schemas.meshes import scene_meshes
from sim import SimulationDiverged, Simulator, build_model, prepare_meshes

COMPLETE, INTERRUPTED, DIVERGED = "complete", "interrupted", "diverged"  # the log's clothsim.run status
STRETCH_LIMIT = 1.1  # Provot's: springs are kept within 10 % of their rest length


@dataclass
class SubstepChoice:
    """What simulation_steps "auto" picked, and why (sim.stability)."""
    substeps: int
    reason: str


@dataclass
class RunResult:
    status: str  # COMPLETE, INTERRUPTED or DIVERGED
    reason: str  # empty when complete
    frames_written: int  # frames the loop produced (and the log holds, if there was one)
    model: object  # the sim.Model that ran
    simulator: Simulator  # its final state, for callers that measure it
    diverged: SimulationDiverged | None = None  # the first bad frame and why, when status is DIVERGED
    warm_up_s: float = 0.0  # loading (or compiling) the kernels, before frame 0: not in any frame's wall time
    log_s: float = 0.0  # spent in the writer's write_frame calls (inline: encoding, compressing, writing)
    setup_s: float = 0.0  # building the model, its mesh grids and the simulator, and writing the log's header:
    # before frame 0, like warm_up_s and apart from it (a scene's mesh files were read with the scene)
    started_inside: str = ""  # which closed meshes held masses at frame 0 (started_inside), "" for none


def versions() -> dict:
    import numba
    import numpy
    return {"clothsim": clothsim_version(), "numpy": numpy.__version__, "numba": numba.__version__}


def integrator_of(scene: dict, override: str | None = None) -> str:
    return override or scene["simulation"].get("integrator", "verlet")


def resolve_substeps(scene: dict, source: str, integrator: str, frames: int, meshes=None) -> SubstepChoice | None:
    """simulation_steps "auto": the fewest substeps stable for the integrator and within simulation.tolerance,
    from short trial runs (sim.stability); None when the scene gives its own."""
    settings = scene["simulation"]
    if settings["simulation_steps"] != "auto":
        return None
    from sim.stability import choose_substeps
    horizon = min(0.5, max(frames - 1, 1) / float(settings["frames_per_sec"]))
    try:
        choice = choose_substeps(scene, integrator, float(settings["tolerance"]), horizon=horizon,
                                 meshes=prepare_meshes(scene, scene_meshes(scene)) if meshes is None else meshes)
    except ValueError as exc:
        raise UserError(f"{source}: simulation.simulation_steps: auto: {exc}") from None
    return SubstepChoice(choice.substeps, choice.reason)


def solver_settings(model, integrator: str, choice: SubstepChoice | None = None) -> dict:
    """The /scene message's solver block (its keys and values are part of the log's bytes)."""
    mode = model.self_collision
    solver = {"integrator": integrator, "substeps": model.substeps, "dt": model.dt,
              "frames_per_sec": model.frames_per_sec, "stretch_limit": STRETCH_LIMIT,
              "self_collision": mode.label, "enabled_springs": list(model.enabled_kinds)}
    if choice is not None:
        solver["substeps_auto"] = choice.reason
    return solver


def started_inside(scene: dict, model) -> str:
    """Which still, closed meshes hold some of the cloth's masses at frame 0 (MeshCollider.inside: "400 of 400
    masses started inside mesh[0] (box.obj)"), or "". Such a mesh pushes them out to its surface:
    a whole cloth in a closed box is thrown at its walls and the run diverges."""
    parts = []
    for i, (collider, path) in enumerate(zip(model.meshes, model.mesh_paths)):
        count = 0 if path >= 0 else int(collider.inside(model.rest_positions).sum())
        if count:
            parts.append(f"{count} of {model.num_masses} masses started inside mesh[{i}] ({scene['mesh'][i]['file']})")
    return "; ".join(parts)


def _never() -> bool:
    return False


def run_to_log(scene: dict, source: str, frames: int, writer=None, *, integrator: str | None = None,
               substeps: int | None = None, choice: SubstepChoice | None = None,
               stop: Callable[[], bool] = _never, on_frame: Callable | None = None,
               solver_options: dict | None = None) -> RunResult:
    """Simulate frames 0..frames-1 of a loaded, validated scene (named `source` in the log) into `writer`
    (a schemas.log.LogWriter, or None to only run), calling on_frame(frame) after each. `substeps` overrides
    the scene's; `choice` is simulation_steps "auto" resolved already (else it is resolved here). The writer is
    closed with the run's status; a diverged run keeps the frames before the first bad one. I/O errors
    propagate."""
    integrator = integrator_of(scene, integrator)
    started = time.perf_counter()
    meshes = prepare_meshes(scene, scene_meshes(scene))  # the files read (and grids built) once
    if substeps is None and choice is None:
        choice = resolve_substeps(scene, source, integrator, frames, meshes)
    if substeps is None and choice is not None:
        substeps = choice.substeps
    model = build_model(scene, substeps, meshes)
    simulator = Simulator(model, integrator, **(solver_options or {}))
    inside = started_inside(scene, model)
    warm_up_s = simulator.warm_up()
    if writer is not None:
        writer.write_header(scene, solver_settings(model, integrator, choice), source, versions(),
                            model.num_width_points, model.num_height_points, model.triangles, model.uvs,
                            model.pinned_indices, [(m.vertices, m.triangles, m.closed) for m in model.meshes])
    setup_s = time.perf_counter() - started - warm_up_s
    status, reason, written, diverged, log_s = COMPLETE, "", 0, None, 0.0
    try:
        for frame in simulator.frames(frames):
            if writer is not None:
                started = time.perf_counter()
                stats = frame.stats if frame.collider_poses is None else \
                    {**frame.stats, POSES_KEY: frame.collider_poses}  # the moving colliders' poses
                writer.write_frame(frame.index, frame.sim_time, frame.positions, frame.normals, stats)
                log_s += time.perf_counter() - started
            written += 1
            if on_frame is not None:
                on_frame(frame)
            if stop():
                status, reason = INTERRUPTED, f"stopped by the user after frame {frame.index}"
                break
    except SimulationDiverged as exc:
        status, diverged = DIVERGED, exc
        reason = (f"{exc}; the log keeps frames 0..{exc.frame - 1}. " +
                  (f"{inside}, a closed mesh that pushes them out to its surface: start the cloth outside it (a "
                   f"mesh with a face removed is open, and a cloth may lie inside it)" if inside else
                   f"Use more substeps (--set simulation.simulation_steps=N, now {model.substeps}) or a stable "
                   f"integrator"))
    if writer is not None:
        writer.close(status, reason, warm_up_s)
    return RunResult(status, reason, written, model, simulator, diverged, warm_up_s, log_s, setup_s, inside)
