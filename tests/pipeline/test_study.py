"""A tiny `clothsim study` (2 integrators x 2 substep counts on an 8x8 cloth) and a tiny ablation, end to end
through worker processes; and the Pareto front."""
import csv
import math

import pytest

from pipeline.cli.main import main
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
