"""Figures for experiments (matplotlib, PNG or SVG by the file name)."""
from __future__ import annotations


import numpy as np


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def target_colour(pct: float) -> str:
    """The Chapter 6 colour bands of the item target reached: 100% green ... below 70% red."""
    if pct >= 100:
        return "#2e7d32"
    if pct >= 90:
        return "#9ccc65"
    if pct >= 80:
        return "#ffca28"
    if pct >= 70:
        return "#fb8c00"
    return "#c62828"


def natural_key(name: str) -> tuple:
    """Sort condition names with their numbers as numbers ("speed=20" before "speed=100").

    >>> sorted(["speed=100", "speed=20", "engineered=10", "speed=3"], key=natural_key)
    ['engineered=10', 'speed=3', 'speed=20', 'speed=100']
    """
    import re
    return tuple((0, float(p), "") if re.fullmatch(r"\d+(?:\.\d+)?", p) else (1, 0.0, p)
                 for p in re.split(r"(\d+(?:\.\d+)?)", str(name)) if p)


def box_plot(groups: dict, metric: str, path, title: str = "", targets: dict | None = None):
    """groups: {(condition, robots): [values]}; one box per condition, grouped by swarm size.
    targets: {(condition, robots): median % of the item target} colours the boxes."""
    plt = _plt()
    conds = sorted(dict.fromkeys(c for c, _ in groups), key=natural_key)
    sizes = sorted({n for _, n in groups}, key=lambda x: (x is None, x))
    fig, ax = plt.subplots(figsize=(max(5, 1.2 * len(conds) * len(sizes) + 2), 4.5))
    pos, data, labels, colours = [], [], [], []
    for i, n in enumerate(sizes):
        for j, c in enumerate(conds):
            if (c, n) in groups:
                pos.append(i * (len(conds) + 1) + j)
                data.append(groups[(c, n)])
                labels.append(c if len(sizes) == 1 else f"{c}\n{n} robots")
                colours.append(target_colour(targets[(c, n)]) if targets else f"C{j}")
    bp = ax.boxplot(data, positions=pos, widths=0.7, patch_artist=True)
    for patch, col in zip(bp["boxes"], colours):
        patch.set_facecolor(col)
        patch.set_alpha(0.6)
    ax.set_xticks(pos)
    ax.set_xticklabels(labels, fontsize=8, rotation=0 if len(pos) < 7 else 45, ha="center" if len(pos) < 7 else "right")
    ax.set_ylabel(metric)
    ax.set_title(title, fontsize=10)
    if targets:
        from matplotlib.patches import Patch
        ax.legend(handles=[Patch(color=target_colour(p), alpha=0.6, label=l) for p, l in
                           ((100, "100% of target"), (90, ">= 90%"), (80, ">= 80%"), (70, ">= 70%"), (0, "< 70%"))],
                  fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def time_series(series: dict, metric: str, path, title: str = ""):
    """series: {(condition, robots): [[{tick, metric...}, ...] per replicate]}; the mean with a
    95% confidence band per condition, over time (s)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    for k, ((c, n), reps) in enumerate(series.items()):
        length = min(len(r) for r in reps)
        if length == 0:
            continue
        t = np.array([s["tick"] for s in reps[0][:length]]) / 10.0
        v = np.array([[s[metric] for s in r[:length]] for r in reps])
        mean = v.mean(axis=0)
        half = 1.96 * v.std(axis=0, ddof=1) / np.sqrt(len(v)) if len(v) > 1 else np.zeros_like(mean)
        label = c if n is None else f"{c} ({n} robots)"
        ax.plot(t, mean, color=f"C{k}", label=label)
        ax.fill_between(t, mean - half, mean + half, color=f"C{k}", alpha=0.2, lw=0)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(metric)
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def a_test_curve(values, As, baseline, param: str, path, title: str = ""):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 3.8))
    ax.plot(values, As, "o-", ms=3)
    for y, ls in ((0.5, "-"), (0.56, ":"), (0.44, ":"), (0.64, "--"), (0.36, "--"), (0.71, "-."), (0.29, "-.")):
        ax.axhline(y, color="#999999", ls=ls, lw=0.8)
    ax.axvline(baseline, color="#c62828", lw=0.8)
    ax.set_ylim(0, 1)
    ax.set_xlabel(param)
    ax.set_ylabel(f"A-test against {param} = {baseline:g}")
    ax.set_title(title + "  (dotted small, dashed medium, dash-dot large)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
