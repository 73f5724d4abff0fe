"""The study's two charts: error against cost per case (with the Pareto front, the reference setting and the
reference's own step-halving change), and the stability map (stable or diverged per substeps and ks, against
the predicted explicit limit)."""
from __future__ import annotations

from pathlib import Path

from pipeline.experiments.study.plan import COMPARISON, SCENE_SETTING, grid_overrides
from pipeline.experiments.study.score import converged, pareto_front, reference_change
from pipeline.stages.outputs import write_with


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


def plot_error_vs_cost(results: list, cases: list, integrators: list, path: Path, settings: dict | None = None) -> None:
    """settings: case -> (integrator, substeps) marked as the scene's own setting (default: the reference's
    verlet at 30 for every case); a case whose reference does not converge is titled so, and the errors it
    cannot resolve are shaded."""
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
        own = ("verlet", SCENE_SETTING[0]) if settings is None else settings.get(case)
        if own is not None:
            for r in (r for r in good if r["integrator"] == own[0] and r["substeps"] == own[1]):
                ax.plot(r["cpu_per_sim_second"], r["max_error"], "*", color="red", ms=14, zorder=5,
                        label=f"{'the scene' if settings else 'reference'}'s setting ({own[0]}, {own[1]})")
        floor = reference_change(results, case)
        if floor is not None and floor > 0:
            ax.axhline(floor, color="grey", lw=1, ls=":", label="reference's own change at half its step")
        ax.set_title(case)
        diverged = sorted({(r["integrator"], r["substeps"]) for r in runs if r["diverged"]})
        if diverged:
            text = "diverged: " + ", ".join(f"{i}@{n}" for i, n in diverged)
            ax.text(0.02, 0.02, text, transform=ax.transAxes, fontsize=7, color="firebrick", wrap=True)
        ax.set_xscale("log")
        ax.set_yscale("log")
        if not converged(floor):  # said on the chart, not left to be read off it
            low, high = ax.get_ylim()
            ax.axhspan(low, 2 * floor, color="grey", alpha=0.18, label="not resolved: the reference is off")
            ax.set_ylim(low, max(high, 4 * floor))
            ax.set_title(f"{case}: reference NOT converged\n(halving its step moves it {floor * 100:.2g} % of the size)",
                         color="firebrick", fontsize=10)
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlabel("CPU seconds (one core) per simulated second")
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].set_ylabel("max vertex error at the end / cloth size")
    axes[0][0].legend(fontsize=8, loc="upper right")
    fig.suptitle("Error against cost (numbers: substeps per frame)")
    fig.tight_layout()
    write_with(path, lambda side: fig.savefig(side, dpi=120))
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
    write_with(path, lambda side: fig.savefig(side, dpi=120))
    plt.close(fig)


def plot_stability_strip(results: list, cases: list, integrators: list, substeps: list, path: Path,
                         scenes: dict) -> None:
    """A user's scene at its own stiffness: per case and integrator, which substep counts ran and which
    diverged (the study's own runs), with verlet's predicted explicit limit for the case's scene (`scenes`:
    case -> the scene as studied)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.ticker
    import matplotlib.pyplot as plt

    rows = [(case, integrator) for case in cases for integrator in integrators]
    fig, ax = plt.subplots(figsize=(7.5, 0.9 + 0.42 * len(rows)))
    for y, (case, integrator) in enumerate(rows):
        runs = [r for r in results if r["section"] == "study" and r["case"] == case and r["integrator"] == integrator]
        for diverged, style in ((False, dict(marker="o", color="tab:green")),
                                (True, dict(marker="x", color="tab:red", ms=8, mew=2))):
            xs = [r["substeps"] for r in runs if bool(r["diverged"]) == diverged]
            ax.plot(xs, [y] * len(xs), ls="none", label=("diverged" if diverged else "stable") if y == 0 else None,
                    **style)
        limit = predicted_limit(scenes[case])
        if limit is not None and integrator == "verlet":
            ax.plot([limit, limit], [y - 0.35, y + 0.35], "k--", lw=1,
                    label="predicted explicit limit" if y == rows.index((case, "verlet")) and case == cases[0] else None)
    ax.set_yticks(range(len(rows)), [f"{c}: {i}" for c, i in rows], fontsize=8)
    ax.set_ylim(len(rows) - 0.5, -0.5)
    ax.set_xscale("log")
    ax.set_xlim(min(substeps) / 1.5, max(substeps) * 1.5)
    ax.set_xticks(substeps)
    ax.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
    ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.tick_params(axis="x", labelsize=7)
    ax.set_xlabel("substeps per frame")
    ax.grid(True, axis="x", alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title("Stability at the scene's own stiffness (the study's runs, no stretch limit)", fontsize=10)
    fig.tight_layout()
    write_with(path, lambda side: fig.savefig(side, dpi=120))
    plt.close(fig)


def predicted_limit(scene: dict) -> float:
    """The fewest stable verlet substeps per frame that sim.stability predicts for a scene."""
    from sim import build_model
    from sim.stability import critical_step
    model = build_model({**scene, "mesh": []}, 1)  # the springs alone set the critical step
    return 1.0 / model.frames_per_sec / critical_step(model)
