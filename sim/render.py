"""Pictures of runs: the arena with robot paths coloured by state (PNG/SVG), an animation
(GIF), and hormone traces (like the thesis' Figures 4.2, 5.2, 6.4)."""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

FLOOR_COLOURS = {"wood": "#e8d3b0", "grass": "#cfe8c0", "rough": "#d9d4cc", "nest": "#f6e7a6"}


def _mpl():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def draw_arena(ax, sim, r=None):
    from matplotlib.patches import Polygon, Rectangle
    sc = sim.scenario
    ax.add_patch(Polygon(sim.boundary, closed=True, fc="#fafafa", ec="none", zorder=0))
    for reg in sc.regions:
        x0, y0, x1, y1 = reg.rect
        colour = FLOOR_COLOURS.get(reg.floor if reg.kind == "area" else "nest", "#eeeeee")
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fc=colour, ec="none", alpha=0.8, zorder=0.5))
        ax.text((x0 + x1) / 2, (y0 + y1) / 2, reg.name, ha="center", va="center", fontsize=8, color="#777777",
                zorder=0.6)
    for (x1, y1, x2, y2), g in zip(sim.W.walls, sim.W.wall_group):
        name = next((k for k, v in sim.wall_groups.items() if v == g), "")
        ax.plot([x1, x2], [y1, y2], color="#333333" if g != -2 else "black", lw=2.0 if g == -2 else 1.6,
                ls="--" if name and any(e.remove_wall == name for e in sc.events) else "-", zorder=3)
    if r is not None and r.items0 is not None and len(r.items0):
        ax.scatter(r.items0[:, 0], r.items0[:, 1], s=6, c="#2e7d32", marker="s", zorder=2, label="items (start)")
    xs = [p[0] for p in sim.boundary]
    ys = [p[1] for p in sim.boundary]
    ax.set_xlim(min(xs) - 0.3, max(xs) + 0.3)
    ax.set_ylim(min(ys) - 0.3, max(ys) + 0.3)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def render_run(sim, r, path, seed=0):
    plt = _mpl()
    states = sim.ctl.layout.states or ["-"]
    cmap = plt.get_cmap("tab10")
    path = Path(path)
    P = r.paths
    title = f"{sim.ctl.model.name} in {sim.scenario.name}: {sim.n_robots} robots, seed {seed}"
    if path.suffix.lower() == ".gif":
        from matplotlib.animation import FuncAnimation, PillowWriter
        fig, ax = plt.subplots(figsize=(7, 7))
        draw_arena(ax, sim, r)
        ax.set_title(title, fontsize=10)
        dots = ax.scatter([], [], s=30, zorder=4)
        label = ax.text(0.01, 0.99, "", transform=ax.transAxes, va="top", fontsize=9)
        frames = [k for k in range(P.shape[0]) if not np.all(np.isnan(P[k, :, 0]))]

        def update(k):
            ok = ~np.isnan(P[k, :, 0])
            dots.set_offsets(P[k, ok, :2])
            dots.set_color([cmap(int(s) % 10) for s in P[k, ok, 2]])
            label.set_text(f"t = {k * (sim.n_ticks // max(1, P.shape[0] - 1)) / 10:.0f} s")
            return dots, label
        anim = FuncAnimation(fig, update, frames=frames, blit=False)
        anim.save(path, writer=PillowWriter(fps=12))
        plt.close(fig)
        return
    fig, ax = plt.subplots(figsize=(8, 8))
    draw_arena(ax, sim, r)
    for i in range(P.shape[1]):
        xs, ys, ss = P[:, i, 0], P[:, i, 1], P[:, i, 2]
        ok = ~np.isnan(xs)
        if ok.sum() < 2:
            continue
        xs, ys, ss = xs[ok], ys[ok], ss[ok]
        for s in np.unique(ss):
            m = ss == s
            ax.scatter(xs[m], ys[m], s=1.2, color=cmap(int(s) % 10), zorder=1.5)
        ax.scatter(xs[-1:], ys[-1:], s=25, color=cmap(int(ss[-1]) % 10), edgecolors="black", linewidths=0.5, zorder=4)
    from matplotlib.lines import Line2D
    handles = [Line2D([0], [0], marker="o", ls="", color=cmap(k % 10), label=s) for k, s in enumerate(states)]
    handles.append(Line2D([0], [0], marker="s", ls="", color="#2e7d32", label="items at start"))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1), fontsize=8, title="state", frameon=False)
    ax.set_title(title + f"\n{r.delivered} items delivered by tick {r.stop_tick}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def read_trace(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows or rows[0][:2] != ["tick", "robot"] or rows[0][-1] != "state":
        raise ValueError(f"{path}: not a trace written by `endocrine run --trace` (header tick,robot,...,state)")
    head, body = rows[0], rows[1:]
    data = {}
    for line_no, row in enumerate(body, 2):
        if len(row) != len(head):
            raise ValueError(f"{path}:{line_no}: {len(row)} values, the header has {len(head)}")
        try:
            robot = int(row[1])
            vals = [float(v) for v in row[:-1]]
        except ValueError:
            raise ValueError(f"{path}:{line_no}: not a number") from None
        data.setdefault(robot, []).append((vals, row[-1]))
    return head, data


def plot_trace_file(path, out):
    plt = _mpl()
    head, data = read_trace(path)
    value_cols = [k for k, h in enumerate(head[:-1]) if k >= 2 and not h.startswith(("input:", "output:", "memory:", "prev:"))]
    if not data:
        raise ValueError(f"{path}: no rows")
    robots = sorted(data)
    fig, axes = plt.subplots(len(robots), 1, figsize=(10, 3.2 * len(robots)), squeeze=False, sharex=True)
    cmap = plt.get_cmap("tab10")
    for ax, rid in zip(axes[:, 0], robots):
        rows = data[rid]
        t = np.array([v[0] for v, _ in rows]) / 10.0
        states = [s for _, s in rows]
        names = list(dict.fromkeys(states))
        start = 0
        for k in range(1, len(states) + 1):
            if k == len(states) or states[k] != states[start]:
                ax.axvspan(t[start], t[min(k, len(t) - 1)], color=cmap(names.index(states[start]) % 10), alpha=0.12, lw=0)
                start = k
        for c in value_cols:
            ax.plot(t, [v[c] for v, _ in rows], label=head[c], lw=1.2)
        ax.set_ylabel(f"robot {rid}")
        ax.legend(loc="upper right", fontsize=8, ncol=3)
        from matplotlib.patches import Patch
        ax2 = ax.twinx()
        ax2.set_yticks([])
        ax2.legend(handles=[Patch(color=cmap(k % 10), alpha=0.3, label=s) for k, s in enumerate(names)],
                   loc="upper left", fontsize=8, title="state")
    axes[-1, 0].set_xlabel("time (s)")
    fig.suptitle(f"hormones over time ({Path(path).name})")
    fig.tight_layout()
    fig.savefig(out, dpi=130)
    plt.close(fig)
