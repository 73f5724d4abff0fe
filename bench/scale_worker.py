"""One simulator in its own process, driven over stdin/stdout by bench.scale: run as a script
(`python bench/scale_worker.py`) with PYTHONPATH at the tree whose solver it should use, so the same file
drives this tree and a copy of an older commit. It uses only what both have: schemas.scene and sim's
Simulator, build_model.

Requests, one JSON line each, answered with one JSON line:
  {"setup": {"scene", "points", "self_collision", "parallel", "substeps"}}  -> {"masses", "substeps", "rss_mb"}
  {"frames": k}       -> {"seconds", "threaded_share"}: k more frames; the share of substeps so far on threads
  {"digest": true}    -> {"digest"}: sha256 of the positions and last positions now
  {"shares": true}    -> {"self_collision_s", "provot_s", "substep_s"}: one thread, on copies of the state now
  {"memory": true}    -> {"peak_mb", "rss_mb"}
"""
from __future__ import annotations

import hashlib
import json
import resource
import sys
import time
from pathlib import Path


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize() / 2**20


def _best(run, repeats: int = 5) -> float:
    run()
    best = float("inf")
    for _ in range(repeats):
        started = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - started)
    return best


def _shares(sim) -> dict:
    """One thread's time for a self-collision pass, a Provot pass and a whole substep, on copies of the state."""
    from sim.integrators.verlet import VerletIntegrator
    from sim.state import State
    model = sim.model
    corrections = sim.integrator.corrections
    x0, last0 = sim.state.positions.copy(), sim.state.last_positions.copy()
    x = x0.copy()

    def self_collision():
        x[...] = x0
        corrections.self_collide(x)

    def provot():
        x[...] = x0
        corrections.limit_stretch(x)

    one = VerletIntegrator(model, parallel=False)
    a, b = State.at_rest(model), State.at_rest(model)

    def substep():
        a.positions[...] = x0
        a.last_positions[...] = last0
        one.advance(a, b, model.dt, 1)

    def copy():
        x[...] = x0

    base = _best(copy)
    has_self = corrections.hash is not None
    return {"self_collision_s": _best(self_collision) - base if has_self else 0.0,
            "provot_s": _best(provot) - base, "substep_s": _best(substep) - 2 * base}


def main() -> int:
    here = Path(__file__).resolve().parent  # run as a script, its folder comes first: bench/sim.py is not sim
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != here]
    rss_start = _rss_mb()
    sim = run = None
    for line in sys.stdin:
        request = json.loads(line)
        if "setup" in request:
            from schemas.scene import load_scene, resize_overrides
            from sim import Simulator, build_model
            s = request["setup"]
            overrides = resize_overrides(s["scene"], s["points"]) if s["points"] else []
            overrides.append(f"simulation.self_collision={'true' if s['self_collision'] else 'false'}")
            if s.get("substeps"):
                overrides.append(f"simulation.simulation_steps={s['substeps']}")
            scene, _ = load_scene(s["scene"], overrides)
            options = {} if s["parallel"] is None else {"parallel": s["parallel"]}
            sim = Simulator(build_model(scene), **options)
            sim.warm_up()
            run = sim.frames(10**9)
            next(run)  # frame 0, the initial state
            answer = {"masses": sim.model.num_masses, "substeps": sim.model.substeps, "rss_mb": _rss_mb(),
                      "rss_start_mb": rss_start}
        elif "frames" in request:
            started = time.perf_counter()
            for _ in range(request["frames"]):
                next(run)
            answer = {"seconds": time.perf_counter() - started}
            done = getattr(getattr(sim.integrator, "thread_choice", None), "substeps_run", None)
            if done:  # a tree whose thread choice counts (not 950c23e's)
                answer["threaded_share"] = done[True] / max(1, done[True] + done[False])
        elif "digest" in request:
            h = hashlib.sha256(sim.state.positions.tobytes())
            h.update(sim.state.last_positions.tobytes())
            answer = {"digest": h.hexdigest()}
        elif "shares" in request:
            answer = _shares(sim)
        elif "memory" in request:
            answer = {"peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, "rss_mb": _rss_mb()}
        else:
            answer = {"error": f"unknown request {sorted(request)}"}
        print(json.dumps(answer), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
