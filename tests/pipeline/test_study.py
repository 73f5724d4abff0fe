"""A tiny `clothsim study` (2 integrators x 2 substep counts on an 8x8 cloth) and a tiny ablation, end to end
through worker processes; and the Pareto front."""
import csv
import json
import math

import pytest

from pipeline.cli.main import main
from pipeline.experiments.study.plan import USER_REFERENCE_SUBSTEPS, USER_SUBSTEPS
from pipeline.experiments.study.score import pareto_front

PNG = b"\x89PNG\r\n\x1a\n"


def read_rows(path):
    with path.open() as f:
        return list(csv.DictReader(f))


def test_pareto_front():
    points = [(1.0, 0.5), (2.0, 0.6), (3.0, 0.1), (0.5, 0.9), (4.0, 0.1), (5.0, 0.01)]
    assert pareto_front(points) == [(0.5, 0.9), (1.0, 0.5), (3.0, 0.1), (5.0, 0.01)]


def test_tiny_study(tmp_path, capsys):
    code = main(["study", "--out", str(tmp_path), "--quiet", "--cases", "pinned2", "--integrators",
                 "verlet,implicit", "--substeps", "4,8", "--grid", "8", "--duration", "0.2",
                 "--reference-substeps", "64", "--stability-grid", "6", "--stability-ks", "5e5", "--workers", "2"])
    assert code == 0
    rows = read_rows(tmp_path / "results.csv")
    sections = [r["section"] for r in rows]
    assert sections.count("study") == 4 and sections.count("stability") == 4
    assert sections.count("reference") == 1 and sections.count("reference-check") == 1
    study = {(r["integrator"], int(r["substeps"])): r for r in rows if r["section"] == "study"}
    assert set(study) == {("verlet", 4), ("verlet", 8), ("implicit", 4), ("implicit", 8)}
    for r in study.values():
        assert r["diverged"] == "False" and int(r["grid"]) == 8
        assert 0 < float(r["max_error"]) < 0.05 and float(r["rms_error"]) <= float(r["max_error"])
        assert float(r["wall_per_sim_second"]) > 0 and math.isfinite(float(r["energy_drift"]))
    for integrator in ("verlet", "implicit"):  # the error falls with the step
        assert float(study[(integrator, 8)]["max_error"]) < float(study[(integrator, 4)]["max_error"])
    check = next(r for r in rows if r["section"] == "reference-check")  # the reference is converged
    assert float(check["max_error"]) < 0.5 * min(float(r["max_error"]) for r in study.values())
    stability = {(r["integrator"], int(r["substeps"])): r["diverged"] for r in rows if r["section"] == "stability"}
    assert stability[("verlet", 4)] == "True"  # ks = 5e5 on 6x6 needs ~10 verlet substeps a frame
    assert stability[("implicit", 4)] == "False"
    for name in ("error_vs_cost.png", "stability_map.png"):
        data = (tmp_path / name).read_bytes()
        assert data.startswith(PNG) and len(data) > 10_000
    summary = (tmp_path / "summary.md").read_text()
    assert "| pinned2 | 0.01 |" in summary
    assert "results.csv" in capsys.readouterr().out


def test_tiny_ablation(tmp_path):
    code = main(["study", "--ablation", "--out", str(tmp_path), "--quiet", "--scenes", "pinned2", "--grid", "8",
                 "--duration", "0.1", "--workers", "2", "--repeats", "1"])
    assert code == 0
    rows = {r["part"]: r for r in read_rows(tmp_path / "ablation.csv")}
    assert set(rows) == {"self-collision", "bending springs", "Provot constraint", "collision objects"}
    objects = rows["collision objects"]  # pinned2 has none: removing them changes nothing
    assert objects["in_scene"] == "False" and float(objects["max_vertex_change_m"]) == 0.0
    assert rows["Provot constraint"]["in_scene"] == "True"
    assert rows["bending springs"]["in_scene"] == "True" and float(rows["bending springs"]["max_vertex_change_m"]) > 0
    for row in rows.values():
        assert float(row["with_part"]) > 0 and float(row["without_part"]) > 0
    assert "| pinned2 | collision objects | no |" in (tmp_path / "ablation.md").read_text()


@pytest.mark.slow
def test_the_study_runs_on_a_dask_cluster_as_the_sweep_does(tmp_path):
    """The same executor as sweeps: an existing Dask scheduler gives the same (deterministic) results."""
    distributed = pytest.importorskip("distributed")
    argv = ["study", "--ablation", "--quiet", "--scenes", "pinned2", "--grid", "8", "--duration", "0.1",
            "--repeats", "1"]
    assert main([*argv, "--out", str(tmp_path / "local"), "--workers", "1"]) == 0
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  host="127.0.0.1") as cluster:
        address = cluster.scheduler_address.replace("tcp://", "dask://")
        assert main([*argv, "--out", str(tmp_path / "dask"), "--executor", address]) == 0
    local, remote = (read_rows(tmp_path / where / "ablation.csv") for where in ("local", "dask"))
    changes = [{k: r[k] for k in ("scene", "part", "in_scene", "max_vertex_change_m")} for r in local]
    assert changes == [{k: r[k] for k in ("scene", "part", "in_scene", "max_vertex_change_m")} for r in remote]
    assert any(float(c["max_vertex_change_m"]) > 0 for c in changes)


def test_bad_arguments(tmp_path, capsys):
    assert main(["study", "--out", str(tmp_path), "--cases", "nope"]) == 2
    assert "--cases: unknown case 'nope'" in capsys.readouterr().err
    assert main(["study", "--out", str(tmp_path), "--integrators", "rk4"]) == 2
    assert main(["study", "--out", str(tmp_path), "--substeps", "a,b"]) == 2


def _scene_file(tmp_path, make_scene, friction: float):
    """A scene file the project has never seen: an 8x8 cloth falling onto a sphere above a plane."""
    scene = make_scene(sphere=[{"origin": [0.5, 0.6, 0.5], "radius": 0.3, "friction": friction}],
                       plane=[{"point": [0, 0.2, 0], "normal": [0, 1, 0], "friction": friction}],
                       simulation={"simulation_steps": 6})
    path = tmp_path / f"drape_{friction:g}.json"
    path.write_text(json.dumps(scene))
    return path


TINY = ["--quiet", "--integrators", "verlet,xpbd", "--duration", "0.5", "--workers", "2"]


def test_a_users_scene_gets_every_row_the_charts_and_a_ready_set_line(tmp_path, make_scene, capsys):
    scene = _scene_file(tmp_path, make_scene, friction=0.0)
    assert main(["study", str(scene), "--out", str(tmp_path / "out"), *TINY]) == 0  # the default substeps
    rows = read_rows(tmp_path / "out" / "results.csv")
    study = {(r["integrator"], int(r["substeps"])) for r in rows if r["section"] == "study"}
    assert study == {(i, n) for i in ("verlet", "xpbd") for n in (*USER_SUBSTEPS, 6)}  # and the scene's own 6
    reference = next(r for r in rows if r["section"] == "reference")
    assert int(reference["substeps"]) == USER_REFERENCE_SUBSTEPS
    assert {r["case"] for r in rows} == {"drape_0"} and not any(r["section"] == "stability" for r in rows)
    for name in ("error_vs_cost.png", "stability_strip.png"):
        assert (tmp_path / "out" / name).read_bytes().startswith(PNG)
    out = capsys.readouterr().out
    assert "converged" in out and "NOT" not in out
    line = next(line for line in out.splitlines() if line.startswith("  under 1 % of its size:"))
    assert f"clothsim simulate {scene} --set simulation.integrator=" in line
    assert "--set simulation.simulation_steps=" in line


def test_a_scene_with_friction_is_flagged_with_its_step_halving_change(tmp_path, make_scene, capsys):
    scene = _scene_file(tmp_path, make_scene, friction=0.5)
    assert main(["study", str(scene), "--out", str(tmp_path / "out"), *TINY, "--substeps", "4",
                 "--reference-substeps", "64"]) == 0
    rows = read_rows(tmp_path / "out" / "results.csv")
    change = float(next(r for r in rows if r["section"] == "reference-check")["max_error"])
    assert change > 0.0005  # friction applied once per substep: the reference moves with its step
    out = capsys.readouterr().out
    assert f"does NOT converge: halving its step moves it by {change * 100:.3g} % of the cloth's size" in out
    assert "contact with friction" in out
    assert "under 0.1 % of its size: not resolved" in out  # not silently given a winner
    assert "| drape_0.5 | 0.001 | not resolved |" in (tmp_path / "out" / "summary.md").read_text()
