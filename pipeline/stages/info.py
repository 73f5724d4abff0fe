"""What a log holds, read from its index: `describe(log) -> dict` for `clothsim info` and its --json."""
from __future__ import annotations

from pipeline.stages.outputs import side_names_of
from pipeline.stages.motion_summary import what_moves


def describe(log) -> dict:
    cloth = log.scene["cloth"]
    return {
        "path": str(log.path), "size_bytes": log.size_bytes, "schema_version": log.schema_version,
        "source": log.source, "versions": log.versions,
        "grid": [cloth["num_width_points"], cloth["num_height_points"]],
        "spheres": len(log.scene.get("sphere", [])), "planes": len(log.scene.get("plane", [])),
        "meshes": [{"name": c.name, "file": c.file, "triangles": c.num_triangles, "vertices": int(c.vertices.shape[0]),
                    "closed": c.closed, "friction": c.friction} for c in log.colliders if c.kind == "mesh"],
        "moves": what_moves(log.scene), "colliders_move": log.colliders_move,
        "solver": log.solver, "frames": log.frame_count, "frames_per_sec": log.frames_per_sec,
        "time_span": [0.0, log.duration],
        "state": ("finalised" if log.finalised else "recovered") + (", damaged" if any(
            "corrupt" in w for w in log.warnings) else ""),
        "run": log.run, "warnings": log.warnings,
        "warm_up_s": float(log.run["warm_up_s"]) if log.run.get("warm_up_s") else None,
        "side_logs": [str(p) for p in side_names_of(log.path)],  # replacements writing, or killed before the end
    }
