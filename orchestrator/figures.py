"""PNG figures of the experiments' results and of a run's learning curve, with 95% intervals.
matplotlib is an optional extra (`pip install 'igrl[figures]'`), imported here only: without it
the numbers are still written and `draw` says how to get the figures."""

from __future__ import annotations

from pathlib import Path

from agent_worker.params import write_atomically

from .experiments import AGENTS

HOW = "pip install 'igrl[figures]' (matplotlib), then: igrl experiment replot --out {folder}"


def _pyplot():
    """matplotlib.pyplot drawing to files, or None without matplotlib."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    return plt


def draw(result: dict, folder: Path) -> tuple[list[Path], str | None]:
    """The figures of `result` in `folder`; or no figure and the way to get them."""
    plt = _pyplot()
    if plt is None:
        return [], "no figures: matplotlib is not installed; " + HOW.format(folder=folder)
    kind = result["experiment"]
    if kind == "table2":
        paths = [_table2(plt, result, folder)]
    elif kind == "tune":
        paths = [_tune(plt, result, folder)]
    else:
        paths = [_curves(plt, result, folder)]
    plt.close("all")
    return paths, None


def draw_curve(summary: dict, path: Path) -> bool:
    """The learning curve of a run of `igrl train` or `igrl run` (its summary, docs/cli.md) as a
    PNG at `path`, written atomically, a grey line where each experiment of its curriculum after
    the first begins; False, and nothing written, without matplotlib."""
    plt = _pyplot()
    if plt is None:
        return False
    curve = summary["curve"]
    fig, ax = plt.subplots(figsize=(8, 5))
    worlds = f"{summary['batch']} world{'s' * (summary['batch'] != 1)}"
    _band(ax, curve["ticks"], curve["efficiency"], f"{worlds}, seed {summary['seed']}")
    for experiment in summary["experiments"][1:]:
        ax.axvline(experiment["first_tick"], color="grey", linewidth=0.6, alpha=0.6)
    ax.set_title(f"learning curve ({summary['runtime']}, {curve['window']} ticks per point)")
    ax.set_xlabel("ticks of learning")
    ax.set_ylabel("fusions per 1000 ticks (95% interval over the worlds)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    try:
        write_atomically(path, lambda f: fig.savefig(f, format="png", dpi=120, bbox_inches="tight"))
    finally:
        plt.close(fig)
    return True


def _band(ax, xs, points, label, style="-", color=None):
    means = [p["mean"] for p in points]
    (line,) = ax.plot(xs, means, style, label=label, color=color)
    if all(p["ci95"] for p in points):
        ax.fill_between(xs, [p["ci95"][0] for p in points], [p["ci95"][1] for p in points],
                        color=line.get_color(), alpha=0.2, linewidth=0)


def _curves(plt, result: dict, folder: Path) -> Path:
    fig, ax = plt.subplots(figsize=(8, 5))
    labels = list(dict.fromkeys(p["curve"] for p in result["points"]))
    groups = list(dict.fromkeys(label.split()[0] for label in labels))  # a group, from scratch and cloned
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for label in labels:
        points = [p for p in result["points"] if p["curve"] == label]
        style = "--" if label.endswith("scratch") and any(lb.endswith("cloned") for lb in labels) else "-"
        colour = colours[groups.index(label.split()[0]) % len(colours)] if len(groups) < len(labels) else None
        _band(ax, [p["tick"] for p in points], points, label, style, colour)
    if result["experiment"] == "fig2":
        ax.axvline(result["curriculum_ticks"], color="grey", linewidth=0.8)
        ax.set_title("2 agents, 2 cubes, 8x8: the curriculum then learning, against learning from scratch")
    else:
        ax.set_title(f"learning in groups on 10x10 ({result['experiment']})")
    ax.set_xlabel("ticks of learning")
    ax.set_ylabel("fusions per 1000 ticks (95% interval)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    path = folder / f"{result['experiment']}.png"
    fig.savefig(path, dpi=120, bbox_inches="tight")
    return path


def _table2(plt, result: dict, folder: Path) -> Path:
    cubes = sorted({c["cubes"] for c in result["cells"]})
    fig, axes = plt.subplots(1, len(cubes), figsize=(3.2 * len(cubes), 3.6), sharey=True, squeeze=False)
    for ax, n_cubes in zip(axes[0], cubes):
        for grid in ("auto", "learned-in-group", "fixed-2a2c", "heuristic", "random"):
            cells = sorted((c for c in result["cells"] if c["grid"] == grid and c["cubes"] == n_cubes),
                           key=lambda c: c["agents"])
            if cells:
                xs = [c["agents"] for c in cells]
                means = [c["mean"] for c in cells]
                lows = [c["mean"] - c["ci95"][0] if c["ci95"] else 0 for c in cells]
                highs = [c["ci95"][1] - c["mean"] if c["ci95"] else 0 for c in cells]
                ax.errorbar(xs, means, yerr=[lows, highs], marker="o", capsize=3, label=grid)
        paper = [(a, c["paper"]) for a in AGENTS for c in result["cells"]
                 if c["grid"] == "fixed-2a2c" and c["cubes"] == n_cubes and c["agents"] == a]
        if paper:
            ax.plot(*zip(*paper), "k:", marker="x", label="paper (2a2c fixed)")
        ax.set_title(f"{n_cubes} cubes")
        ax.set_xlabel("agents")
        ax.set_xticks([a for a in AGENTS if any(c["agents"] == a for c in result["cells"])])
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("fusions per 1000 ticks (95% interval)")
    axes[0][-1].legend(fontsize=7)
    fig.suptitle("Table 2 protocol: 10x10, series of 1000 ticks from random placement", y=1.02)
    path = folder / "table2.png"
    fig.savefig(path, dpi=120, bbox_inches="tight")
    return path


def _tune(plt, result: dict, folder: Path) -> Path:
    alphas = sorted({r["alpha"] for r in result["rows"]})
    betas = sorted({r["beta"] for r in result["rows"]})
    grid = [[next(r["mean"] for r in result["rows"] if r["alpha"] == a and r["beta"] == b) for b in betas]
            for a in alphas]
    fig, ax = plt.subplots(figsize=(1.2 * len(betas) + 2, 1.0 * len(alphas) + 1.5))
    image = ax.imshow(grid, cmap="viridis", aspect="auto")
    ax.set_xticks(range(len(betas)), [f"{b:g}" for b in betas])
    ax.set_yticks(range(len(alphas)), [f"{a:g}" for a in alphas])
    for i, row in enumerate(grid):
        for j, value in enumerate(row):
            ax.text(j, i, f"{value:.1f}", ha="center", va="center", color="white" if value < max(map(max, grid)) / 2
                    else "black")
    ax.set_xlabel("beta")
    ax.set_ylabel("alpha")
    ax.set_title("2a2c after the curriculum, fixed, 10x10: fusions per 1000 ticks")
    fig.colorbar(image)
    path = folder / "tune.png"
    fig.savefig(path, dpi=120, bbox_inches="tight")
    return path



def draw_auto(auto: dict, path: Path) -> bool:
    """The starts an automatic curriculum chose (a run's `auto` record: experiment index -> one
    entry per start) as a PNG at `path`: each start's measured success by the tick it was played
    from, coloured by how far back from a fusion it stood; False, nothing written, without matplotlib."""
    plt = _pyplot()
    if plt is None:
        return False
    entries = [e for record in auto.values() for e in record if e["tries"]]
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    ticks = [e["tick"] for e in entries]
    marks = {"seed": "s", "walk": "o", "replay": "x"}
    for origin, mark in marks.items():
        chosen = [e for e in entries if e["origin"] == origin]
        if chosen:
            dots = top.scatter([e["tick"] for e in chosen], [e["success"] for e in chosen],
                               c=[e["depth"] for e in chosen], marker=mark, s=14, cmap="viridis",
                               vmin=0, vmax=max(1, max(e["depth"] for e in entries)), label=origin)
    fig.colorbar(dots, ax=top, label="ticks of random moves back from a fusion")
    top.set_ylabel("measured success\n(share of worlds fusing in a try)")
    top.legend(fontsize=7, loc="lower right")
    bottom.plot(ticks, [e["depth"] for e in entries], ".", markersize=3)
    bottom.set_ylabel("how far back\n(ticks of random moves)")
    bottom.set_xlabel("tick the start was played from")
    top.set_title("the automatic curriculum's starts")
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
    try:
        write_atomically(path, lambda f: fig.savefig(f, format="png", dpi=120, bbox_inches="tight"))
    finally:
        plt.close(fig)
    return True
