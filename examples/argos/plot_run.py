"""Draw an ARGoS run of the endocrine example from the positions CSV its loop functions wrote.

    python examples/argos/plot_run.py results/sleep_octagon/positions_1.csv -o run.png [--tick 3000]

Robot tracks over the whole run (thin lines), the robots at --tick (default: the last sample)
coloured by model state (a ring when carrying), the items still free at that tick, the octagon
and its nest. ARGoS's own pictures need its Qt/OpenGL visualisation, which the headless build
here leaves out.
"""
import argparse
import csv
import math
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("positions")
    ap.add_argument("-o", "--output", default="run.png")
    ap.add_argument("--tick", type=int, default=None, help="the sample to draw robots and items at")
    ap.add_argument("--apothem", type=float, default=4.0, help="octagon: centre to wall (m)")
    ap.add_argument("--nest-y", type=float, default=2.0, help="the nest is y >= this")
    ap.add_argument("--rect", default=None, metavar="X0,Y0,X1,Y1",
                    help="a rectangular arena instead of the octagon (Chapter 5: 0,0,8,20)")
    ap.add_argument("--nest-rect", default="0,9,8,11", metavar="X0,Y0,X1,Y1", help="with --rect: the nest")
    ap.add_argument("--dark", default="0,0,8,9", metavar="X0,Y0,X1,Y1", help="with --rect: the dark area")
    ap.add_argument("--title", default=None)
    a = ap.parse_args()

    tracks = defaultdict(list)
    at = defaultdict(list)
    with open(a.positions, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise SystemExit(f"{a.positions}: no samples")
    ticks = sorted({int(r["tick"]) for r in rows})
    tick = a.tick if a.tick is not None else ticks[-1]
    if tick not in ticks:
        tick = min(ticks, key=lambda t: abs(t - tick))
    for r in rows:
        t = int(r["tick"])
        if r["kind"] == "robot" and t <= tick:
            tracks[r["id"]].append((float(r["x"]), float(r["y"])))
        if t == tick:
            at[r["kind"]].append(r)

    from matplotlib.patches import Polygon, Rectangle

    if a.rect:
        x0, y0, x1, y1 = (float(v) for v in a.rect.split(","))
        fig, ax = plt.subplots(figsize=(4.2, 8.4))
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fc="white", ec="black", lw=2, zorder=0))
        dx0, dy0, dx1, dy1 = (float(v) for v in a.dark.split(","))
        ax.add_patch(Rectangle((dx0, dy0), dx1 - dx0, dy1 - dy0, fc="0.55", zorder=1))
        nx0, ny0, nx1, ny1 = (float(v) for v in a.nest_rect.split(","))
        ax.add_patch(Rectangle((nx0, ny0), nx1 - nx0, ny1 - ny0, fc="0.8", zorder=1))
        lim = ((x0 - 0.3, x1 + 0.3), (y0 - 0.3, y1 + 0.3))
    else:
        fig, ax = plt.subplots(figsize=(6.4, 6.4))
        # the octagon (flat sides facing the axes) and the nest part of it
        R = a.apothem / math.cos(math.pi / 8)
        poly = [(R * math.cos(math.pi / 8 + k * math.pi / 4), R * math.sin(math.pi / 8 + k * math.pi / 4))
                for k in range(8)]
        ax.fill(*zip(*poly), color="white", ec="black", lw=2, zorder=0)
        nest = Polygon(poly, closed=True, color="0.8", zorder=1)
        ax.add_patch(nest)
        nest.set_clip_path(Rectangle((-a.apothem, a.nest_y), 2 * a.apothem, a.apothem, transform=ax.transData))
        lim = ((-a.apothem - 0.3, a.apothem + 0.3), (-a.apothem - 0.3, a.apothem + 0.3))
    for pts in tracks.values():
        xs, ys = zip(*pts)
        ax.plot(xs, ys, lw=0.5, alpha=0.5, color="tab:gray", zorder=2)
    items = at.get("item", [])
    if items:
        ax.scatter([float(r["x"]) for r in items], [float(r["y"]) for r in items], s=8, c="black", marker="s",
                   label=f"free items ({len(items)})", zorder=3)
    colours = {"search": "tab:blue", "approach": "tab:cyan", "carry": "tab:green", "retreat": "tab:orange",
               "rest": "tab:red", "outbound": "tab:purple"}
    if a.rect:
        colours["search"] = "tab:olive"
    by_state = defaultdict(list)
    for r in at.get("robot", []):
        by_state[r["state"]].append(r)
    for s, rs in by_state.items():
        ax.scatter([float(r["x"]) for r in rs], [float(r["y"]) for r in rs], s=60, c=colours.get(s, "tab:olive"),
                   edgecolors=["black" if r["holding"] == "1" else "none" for r in rs], linewidths=1.5,
                   label=f"{s} ({len(rs)})", zorder=4)
    ax.set_aspect("equal")
    ax.set_xlim(*lim[0])
    ax.set_ylim(*lim[1])
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(a.title or f"ARGoS, t = {tick / 10:.0f} s: tracks, robots by state, free items")
    ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    fig.savefig(a.output, dpi=110)
    print(f"wrote {a.output} (tick {tick})")


if __name__ == "__main__":
    main()
