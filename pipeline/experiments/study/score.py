"""The study's scoring: each run's error against its case's reference solution, the cheapest run under each
tolerance, the Pareto front of error against cost, and the ablation's table."""
from __future__ import annotations

import math

import numpy as np

from pipeline.experiments.study.plan import ABLATION_PARTS, TOLERANCES


def score(results: list) -> list:
    """Errors against each case's reference solution, as fractions of the cloth's size (its larger side);
    energy drift in units of the cloth's weight x width."""
    references = {r["case"]: r for r in results if r["section"] == "reference"}
    for r in results:
        r["rms_error"] = r["max_error"] = r["energy_drift"] = math.nan
        ref = references.get(r["case"]) if r["section"] != "stability" else None
        if ref is None or r["diverged"] or ref["diverged"]:
            continue
        distance = np.linalg.norm(r["positions"] - ref["positions"], axis=1)
        r["rms_error"] = float(np.sqrt((distance ** 2).mean())) / r["size"]
        r["max_error"] = float(distance.max()) / r["size"]
        r["energy_drift"] = (r["energy"] - ref["energy"]) / r["weight_scale"]
    return results


def pareto_front(points: list) -> list:
    """(cost, error, ...) tuples none of which another beats on both: sorted by cost, error falling."""
    front, best = [], math.inf
    for p in sorted(points, key=lambda p: (p[0], p[1])):
        if p[1] < best:
            front.append(p)
            best = p[1]
    return front


def resolved(change, tolerance: float) -> bool:
    """Whether errors under `tolerance` can be told apart, given the reference's own change when its step is
    halved: a reference converging at first order (friction applied once per substep) is itself off by about
    twice that change, so a tolerance needs more than that; an unchecked reference (None) is taken on trust."""
    return change is None or 2 * change < tolerance


def converged(change) -> bool:
    """The reference resolves every tolerance the study reports."""
    return resolved(change, min(TOLERANCES))


def winners(results: list, cases: list) -> list:
    """Per case and tolerance: (case, tolerance, the cheapest run whose max error is under it or None,
    whether the tolerance is resolved at all: if not, no run is named). A run's error counts with the
    reference's own (about twice its step-halving change) added: the distance to the true solution is at most
    the sum."""
    rows = []
    for case in cases:
        runs = [r for r in results if r["section"] == "study" and r["case"] == case and not r["diverged"]]
        change = reference_change(results, case)
        margin = 0.0 if change is None else 2 * change
        for tolerance in TOLERANCES:
            ok = [r for r in runs if r["max_error"] + margin <= tolerance] if resolved(change, tolerance) else []
            best = min(ok, key=lambda r: r["cpu_per_sim_second"]) if ok else None
            rows.append((case, tolerance, best, resolved(change, tolerance)))
    return rows


def reference_change(results: list, case: str):
    """How much the reference moves when its step is halved: errors below this are not resolved."""
    ref = next((r for r in results if r["section"] == "reference" and r["case"] == case), None)
    if ref is None:
        return None
    half = [r for r in results if r["case"] == case and r["integrator"] == ref["integrator"]
            and r["substeps"] == ref["substeps"] // 2 and r["section"] in ("study", "reference-check")]
    return half[0]["max_error"] if half and not half[0]["diverged"] else None



def ablation_rows(results: list, scenes: list) -> list:
    """Per scene and part: the best-of-repeats CPU cost with and without it, and how far the cloth ends up
    from where the full scene puts it."""
    rows = []
    for scene in scenes:
        def best(part):
            runs = [r for r in results if r["case"] == scene and r["part"] == part]
            return min(runs, key=lambda r: r["cpu_per_sim_second"])
        full = best("none")
        for part in ABLATION_PARTS:
            off = best(part)
            if full["diverged"] or off["diverged"]:
                change = math.nan
            else:
                change = float(np.linalg.norm(full["positions"] - off["positions"], axis=1).max())
            rows.append({"scene": scene, "part": part, "in_scene": has_part(scene, part),
                         "with_part": full["cpu_per_sim_second"], "without_part": off["cpu_per_sim_second"],
                         "time_saved_fraction": 1.0 - off["cpu_per_sim_second"] / full["cpu_per_sim_second"],
                         "max_vertex_change_m": change})
    return rows


def has_part(scene_name: str, part: str) -> bool:
    from schemas.scene import load_scene
    from sim import SelfCollision
    scene, _ = load_scene(scene_name)
    mode = SelfCollision.from_scene(scene["simulation"]["self_collision"])
    return {"self-collision": mode != SelfCollision.OFF,
            "bending springs": bool(scene["cloth"]["enable_bending"]), "Provot constraint": True,
            "collision objects": bool(scene["sphere"] or scene["plane"])}[part]
