"""The study's two charts: error against cost per case (with the Pareto front, the reference setting and the
reference's own step-halving change), and the stability map (stable or diverged per substeps and ks, against
the predicted explicit limit)."""
from __future__ import annotations

from pathlib import Path

from pipeline.experiments.study.plan import COMPARISON, SCENE_SETTING, grid_overrides
from pipeline.experiments.study.score import pareto_front, reference_change


def critical_substeps(ks_values, points) -> list:
    """Predicted fewest stable verlet substeps per frame on the stability map's cloth, per ks."""
    from schemas.scene import load_scene
    from sim import build_model
    from sim.stability import critical_step
    out = []
    for ks in ks_values:
        scene, _ = load_scene("pinned2", COMPARISON + grid_overrides("pinned2", points)
                              + [f"cloth.ks={ks:g}"])
        model = build_model(scene, 1)
        out.append(1.0 / model.frames_per_sec / critical_step(model))
    return out


COLOURS = {"verlet": "tab:blue", "xpbd": "tab:orange", "implicit": "tab:green"}


def plot_error_vs_cost(results: list, cases: list, integrators: list, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.ticker
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(cases), figsize=(5.2 * len(cases), 4.6), squeeze=False)
    for ax, case in zip(axes[0], cases):
        runs = [r for r in results if r["section"] == "study" and r["case"] == case]
        good = [r for r in runs if not r["diverged"] and r["max_error"] > 0]
        for integrator in integrators:
            mine = sorted((r for r in good if r["integrator"] == integrator), key=lambda r: r["substeps"])
            if not mine:
                continue
            ax.plot([r["cpu_per_sim_second"] for r in mine], [r["max_error"] for r in mine], "o-", ms=4,
                    color=COLOURS.get(integrator), label=integrator)
            for r in mine:
                ax.annotate(str(r["substeps"]), (r["cpu_per_sim_second"], r["max_error"]), fontsize=6,
                            xytext=(3, 3), textcoords="offset points", color=COLOURS.get(integrator))
        front = pareto_front([(r["cpu_per_sim_second"], r["max_error"]) for r in good])
        if front:
            ax.step([p[0] for p in front], [p[1] for p in front], where="post", color="k", lw=1, ls="--",
                    label="Pareto front")
            ax.plot([p[0] for p in front], [p[1] for p in front], "o", mfc="none", mec="k", ms=9)
        setting = [r for r in good if r["integrator"] == "verlet" and r["substeps"] == SCENE_SETTING[0]]
        for r in setting:
            ax.plot(r["cpu_per_sim_second"], r["max_error"], "*", color="red", ms=14, zorder=5,
                    label="reference setting (verlet, 30)")
        floor = reference_change(results, case)
        if floor is not None and floor > 0:
            ax.axhline(floor, color="grey", lw=1, ls=":", label="reference's own change at half its step")
        diverged = sorted({(r["integrator"], r["substeps"]) for r in runs if r["diverged"]})
        if diverged:
            text = "diverged: " + ", ".join(f"{i}@{n}" for i, n in diverged)
            ax.text(0.02, 0.02, text, transform=ax.transAxes, fontsize=7, color="firebrick", wrap=True)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_title(case)
        ax.set_xlabel("CPU seconds (one core) per simulated second")
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].set_ylabel("max vertex error at t = 1 s / cloth width")
    axes[0][0].legend(fontsize=8, loc="upper right")
    fig.suptitle("Error against cost (numbers: substeps per frame)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_stability(results: list, integrators: list, ks_values: list, substeps: list, points: int,
                   path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.ticker
    import matplotlib.pyplot as plt

    predicted = critical_substeps(ks_values, points)
    fig, axes = plt.subplots(1, len(integrators), figsize=(4.6 * len(integrators), 4.2), squeeze=False,
                             sharey=True)
    for ax, integrator in zip(axes[0], integrators):
        runs = [r for r in results if r["section"] == "stability" and r["integrator"] == integrator]
        ok = [r for r in runs if not r["diverged"]]
        bad = [r for r in runs if r["diverged"]]
        ax.plot([r["substeps"] for r in ok], [r["ks"] for r in ok], "o", color="tab:green", label="stable")
        ax.plot([r["substeps"] for r in bad], [r["ks"] for r in bad], "x", color="tab:red", ms=8, mew=2,
                label="diverged")
        ax.plot(predicted, ks_values, "--", color="k", lw=1, label="predicted explicit limit")
        ax.plot(*SCENE_SETTING, "*", color="gold", mec="k", ms=15, label="reference setting", zorder=5)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlim(min(substeps) / 1.5, max(substeps) * 1.5)
        ax.set_xticks(substeps)
        ax.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.tick_params(axis="x", labelsize=7)
        ax.set_title(integrator)
        ax.set_xlabel("substeps per frame (90 frames/s)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].set_ylabel("ks (N/m)")
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=8)
    fig.suptitle(f"Stability: pinned2 on a {points}x{points} grid, 1 s, no stretch limit")
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    fig.savefig(path, dpi=120)
    plt.close(fig)
