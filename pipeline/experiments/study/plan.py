"""The study's runs: each case (pinned2; pinned2 with ks = 5e5; sphere; or the user's own scenes) with each
integrator over a range of substeps for one simulated second, a reference solution per case (verlet at many
substeps, checked by halving its step), the stability map over spring stiffness on a coarser grid (built-in
cases only: a user's scene gets a stability strip from its own runs), and the ablation's runs (each optional
part of each reference scene off in turn). Provot's limit and self-collision are off in the study: both act
per substep, so they change the model with the step rather than approximate it."""
from __future__ import annotations

from pipeline.errors import UserError
from schemas.scene import resize_overrides

CASES = {  # name -> (built-in scene, overrides)
    "pinned2": ("pinned2", []),
    "pinned2-stiff": ("pinned2", ["cloth.ks=500000"]),
    "sphere": ("sphere", []),
}
STUDIED = ("verlet", "xpbd", "implicit")
SUBSTEPS = (1, 2, 4, 8, 16, 30, 64, 128, 200)
REFERENCE_INTEGRATOR, REFERENCE_SUBSTEPS = "verlet", 400
USER_SUBSTEPS = SUBSTEPS  # `clothsim study SCENE`: see README, "Speed against accuracy", for what they cost
USER_REFERENCE_SUBSTEPS = REFERENCE_SUBSTEPS
COMPARISON = ["simulation.self_collision=false"]  # and stretch_limit=False in the integrator
STABILITY_KS = (500.0, 5000.0, 50000.0, 500000.0, 5000000.0)
STABILITY_GRID = 16
SCENE_SETTING = (30, 5000.0)  # the reference's substeps and ks, marked on both charts
TOLERANCES = (0.1, 0.01, 0.001)  # of the cloth's size (its larger side), for "who wins where"
ABLATION_SCENES = ("pinned2", "pinned4", "sphere", "plane", "selfCollision")
ABLATION_PARTS = ("self-collision", "bending springs", "Provot constraint", "collision objects")
COLUMNS = ["section", "case", "integrator", "substeps", "dt", "ks", "grid", "cpu_per_sim_second",
           "wall_per_sim_second", "rms_error", "max_error", "max_strain", "energy_drift", "diverged",
           "diverged_frame", "reason", "scene"]



def parse_list(text: str, kind, option: str) -> list:
    try:
        values = [kind(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise UserError(f"{option}: expected a comma list, got {text!r}") from None
    if not values:
        raise UserError(f"{option}: empty list")
    return values


def grid_overrides(scene_name: str, points) -> list:
    """The scene at points x points, its pins kept in place (none when points is None: the scene's own)."""
    return [] if points is None else resize_overrides(scene_name, points)


def user_cases(scenes: list) -> dict:
    """SCENE arguments (files or built-in names) as cases, like CASES: each named by its file's stem."""
    from schemas.scene import SceneError, load_scene
    cases = {}
    for text in scenes:
        try:
            _, path = load_scene(text)
        except SceneError as exc:
            raise UserError(str(exc)) from None
        name, n = path.stem, 2
        while name in cases:
            name, n = f"{path.stem}-{n}", n + 1
        cases[name] = (str(path), [])
    return cases


def own_setting(scene: dict):
    """(integrator, substeps) the scene itself asks for, marked on the chart; None for substeps "auto"."""
    steps = scene["simulation"]["simulation_steps"]
    return None if steps == "auto" else (scene["simulation"].get("integrator", "verlet"), int(steps))


def study_tasks(args, cases, integrators, substeps, ks_values, known: dict = CASES, stability: bool = True) -> list:
    """The runs of each case of `known` named in `cases` (the scene, loaded here with the comparison's
    overrides, travels in the task, so a worker needs no scene file), and the stability map's if `stability`."""
    from schemas.scene import SceneError, load_scene
    tasks = []
    for case in cases:
        scene, overrides = known[case]
        grid = grid_overrides(scene, args.grid)
        try:
            data, _ = load_scene(scene, overrides + COMPARISON + grid)
        except SceneError as exc:
            raise UserError(str(exc)) from None
        cells = data["cloth"]["num_width_points"] * data["cloth"]["num_height_points"]
        base = {"section": "study", "case": case, "scene": scene, "duration": args.duration,
                "stretch_limit": False, "grid_guess": cells ** 0.5, "scene_data": data,
                "overrides": overrides + COMPARISON + grid}
        finest = args.reference_substeps
        tasks.append({**base, "section": "reference", "integrator": REFERENCE_INTEGRATOR, "substeps": finest})
        if not (REFERENCE_INTEGRATOR in integrators and finest // 2 in substeps):
            tasks.append({**base, "section": "reference-check", "integrator": REFERENCE_INTEGRATOR,
                          "substeps": finest // 2})
        for integrator in integrators:
            for n in substeps:
                tasks.append({**base, "integrator": integrator, "substeps": n})
    if stability:
        points = args.stability_grid
        for integrator in integrators:
            for ks in ks_values:
                for n in substeps:
                    tasks.append({"section": "stability", "case": "pinned2", "scene": "pinned2",
                                  "integrator": integrator, "substeps": n, "duration": args.duration,
                                  "stretch_limit": False, "grid_guess": points,
                                  "overrides": COMPARISON + grid_overrides("pinned2", points)
                                  + [f"cloth.ks={ks:g}"]})
    return tasks


def ablation_tasks(args, scenes) -> list:
    tasks = []
    for scene in scenes:
        base = {"section": "ablation", "case": scene, "scene": scene, "integrator": "verlet",
                "duration": args.duration, "grid_guess": args.grid or 50,
                "overrides": grid_overrides(scene, args.grid)}
        variants = [{"part": "none"},
                    {"part": "self-collision", "overrides": base["overrides"] + ["simulation.self_collision=false"]},
                    {"part": "bending springs", "overrides": base["overrides"] + ["cloth.enable_bending=false"]},
                    {"part": "Provot constraint", "stretch_limit": False},
                    {"part": "collision objects", "drop_objects": True}]
        for variant in variants:
            for repeat in range(args.repeats):
                tasks.append({**base, **variant, "repeat": repeat})
    return tasks
