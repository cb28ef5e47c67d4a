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


def draw_arena(ax, sim, r=None, items: bool = True):
    """The floor, the regions (clipped to the arena: a nest rectangle drawn past the octagon's
    walls is only the part inside), the walls, and (``items``) the items at the start."""
    from matplotlib.patches import Polygon, Rectangle
    sc = sim.scenario
    floor = Polygon(sim.boundary, closed=True, fc="#fafafa", ec="none", zorder=0)
    ax.add_patch(floor)
    for reg in sc.regions:
        x0, y0, x1, y1 = reg.rect
        colour = FLOOR_COLOURS.get(reg.floor if reg.kind == "area" else "nest", "#eeeeee")
        patch = ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fc=colour, ec="none", alpha=0.8, zorder=0.5,
                                       gid=f"region:{reg.name}"))
        patch.set_clip_path(floor)
        ax.text((x0 + x1) / 2, (y0 + y1) / 2, reg.name, ha="center", va="center", fontsize=8, color="#777777",
                zorder=0.6, clip_on=True).set_clip_path(floor)
    for (x1, y1, x2, y2), g in zip(sim.W.walls, sim.W.wall_group):
        name = next((k for k, v in sim.wall_groups.items() if v == g), "")
        ax.plot([x1, x2], [y1, y2], color="#333333" if g != -2 else "black", lw=2.0 if g == -2 else 1.6,
                ls="--" if name and any(e.remove_wall == name for e in sc.events) else "-", zorder=3)
    if items and r is not None and r.items0 is not None and len(r.items0):
        ax.scatter(r.items0[:, 0], r.items0[:, 1], s=6, c="#2e7d32", marker="s", zorder=2, label="items (start)")
    xs = [p[0] for p in sim.boundary]
    ys = [p[1] for p in sim.boundary]
    ax.set_xlim(min(xs) - 0.3, max(xs) + 0.3)
    ax.set_ylim(min(ys) - 0.3, max(ys) + 0.3)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def frame_every(n_ticks: int, every: int | None = None) -> int:
    """Ticks between two frames of a GIF: ``every`` (``run --render-every``) or enough for at most
    200 frames, and never fewer than 10 ticks (1 s).

    >>> frame_every(3000), frame_every(100_000), frame_every(3000, 50)
    (15, 500, 50)
    """
    return every if every else max(10, n_ticks // 200)


def _state_handles(colours):
    from matplotlib.lines import Line2D
    return [Line2D([0], [0], marker="o", ls="", color=c, label=s) for s, c in colours.items()]


def render_run(sim, r, path, seed=0, every: int | None = None, progress=None):
    """A picture (.png/.svg: every robot's path coloured by state) or an animation (.gif) of a
    replicate run with ``path_every`` = :func:`frame_every`. ``progress(done, total)`` is called
    per GIF frame."""
    from endocrine.style import colour_of, state_colours
    plt = _mpl()
    states = list(sim.ctl.layout.states) or ["-"]
    colours = state_colours(states)
    lut = np.array([colour_of(colours, s) for s in states])
    path = Path(path)
    P = r.paths
    title = f"{sim.ctl.model.name} in {sim.scenario.name}: {sim.n_robots} robots, seed {seed}"
    if path.suffix.lower() == ".gif":
        _render_gif(sim, r, path, title, colours, lut, every or frame_every(sim.n_ticks), progress, seed)
        return
    fig, ax = plt.subplots(figsize=(8, 8))
    draw_arena(ax, sim, r)
    for i in range(P.shape[1]):
        xs, ys, ss = P[:, i, 0], P[:, i, 1], P[:, i, 2]
        ok = ~np.isnan(xs)
        if ok.sum() < 2:
            continue
        xs, ys, ss = xs[ok], ys[ok], ss[ok].astype(int) % len(lut)
        ax.scatter(xs, ys, s=1.2, c=lut[ss], zorder=1.5)
        ax.scatter(xs[-1:], ys[-1:], s=25, color=lut[ss[-1]], edgecolors="black", linewidths=0.5, zorder=4)
    from matplotlib.lines import Line2D
    handles = _state_handles(colours)
    handles.append(Line2D([0], [0], marker="s", ls="", color="#2e7d32", label="items at start"))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1), fontsize=8, title="state", frameon=False)
    ax.set_title(title + f"\n{r.delivered} items delivered by tick {r.stop_tick}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=130, bbox_inches="tight", metadata={"Date": None} if path.suffix.lower() == ".svg" else None)
    plt.close(fig)


def _render_gif(sim, r, path, title, colours, lut, every, progress, seed=0):
    """Blitting: the arena, the legend and the title are drawn once; each frame restores that
    background and draws only the robots and the clock, then Pillow writes every frame with one
    palette (taken from the background, which holds every state colour in its legend)."""
    from PIL import Image
    from endocrine.style import SIM_TICK_S
    plt = _mpl()
    from matplotlib.collections import LineCollection
    P = r.paths
    frames_idx = [k for k in range(P.shape[0]) if not np.all(np.isnan(P[k, :, 0]))]
    views = gif_frames(sim, seed, every, len(frames_idx))
    fig, ax = plt.subplots(figsize=(8.4, 7), dpi=90)
    draw_arena(ax, sim, r, items=False)          # the free items are drawn per frame: pickups show
    ax.set_title(title, fontsize=10)
    from matplotlib.lines import Line2D
    handles = _state_handles(colours)
    if r.items0 is not None and len(r.items0):
        handles.append(Line2D([0], [0], marker="s", ls="", color="#2e7d32", label="free item"))
    handles.append(Line2D([0], [0], color="black", lw=1.2, label="heading"))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1), fontsize=9, title="state",
              frameon=False)
    fig.subplots_adjust(left=0.08, right=0.80, top=0.94, bottom=0.07)
    dots = ax.scatter([], [], s=30, zorder=4, edgecolors="black", linewidths=0.3, animated=True)
    free = ax.scatter([], [], s=6, c="#2e7d32", marker="s", zorder=2, animated=True)
    heads = LineCollection([], colors="black", linewidths=1.2, zorder=5, animated=True)
    ax.add_collection(heads)
    arrow = max(0.18, 2.5 * sim.scenario.robots.radius)
    label = ax.text(0.01, 0.99, "", transform=ax.transAxes, va="top", fontsize=9, animated=True,
                    bbox={"fc": "white", "ec": "none", "alpha": 0.8})
    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    base = Image.fromarray(np.asarray(canvas.buffer_rgba())[..., :3].copy())
    # the palette: the background's colours (arena, legend: every state colour) plus the states' own
    swatch = Image.new("RGB", (base.width, base.height + 8 * len(lut)), "white")
    swatch.paste(base, (0, 0))
    for k, c in enumerate(lut):
        swatch.paste(tuple(int(c[i:i + 2], 16) for i in (1, 3, 5)), (0, base.height + 8 * k, base.width,
                                                                      base.height + 8 * k + 8))
    palette = swatch.quantize(colors=255, method=Image.Quantize.MEDIANCUT)
    frames = []
    for n, k in enumerate(frames_idx):
        ok = ~np.isnan(P[k, :, 0])
        canvas.restore_region(background)
        v = views[n] if n < len(views) else None
        if v is not None:
            free.set_offsets(v["items"])
            ax.draw_artist(free)
            on = v["active"]
            xy = np.column_stack([v["x"][on], v["y"][on]])
            tip = xy + arrow * np.column_stack([np.cos(v["th"][on]), np.sin(v["th"][on])])
            heads.set_segments(np.stack([xy, tip], axis=1))
        dots.set_offsets(P[k, ok, :2])
        dots.set_facecolor(lut[P[k, ok, 2].astype(int) % len(lut)])
        label.set_text(f"t = {k * every * SIM_TICK_S:.0f} s" +
                       (f", {v['delivered']} delivered" if v is not None else ""))
        ax.draw_artist(dots)
        if v is not None:
            ax.draw_artist(heads)
        ax.draw_artist(label)
        rgb = Image.fromarray(np.asarray(canvas.buffer_rgba())[..., :3])
        frames.append(rgb.quantize(palette=palette, dither=Image.Dither.NONE))
        if progress:
            progress(n + 1, len(frames_idx))
    plt.close(fig)
    if not frames:
        raise ValueError("no frame to draw: the run recorded no positions")
    frames[0].save(path, format="GIF", save_all=True, append_images=frames[1:], duration=1000 // 12, loop=0,
                   optimize=False)


def model_family(model, profile, output: str, areas=None) -> list:
    """The member names of the family an output indexes (``type = "area"`` in the profile):
    the model's, or for the host's ``area`` the scenario's ``areas``; else []."""
    spec = profile.outputs.get(output) if profile is not None else None
    if spec is None or model is None:
        return []
    fam = next((f for f in model.families if f.name == spec.type), None)
    if fam is not None and fam.members:
        return list(fam.members)
    return list(areas) if spec.type == "area" and areas else []


def gif_frames(sim, seed: int, every: int, n: int) -> list[dict]:
    """Replicate 0 again, a tick at a time (:class:`endocrine.lab.viewer.Stepper`, which gives the
    same replicate as ``run_replicate``, tick by tick), as the GIF's frames see it: each
    robot's position, heading and activity, the free items and the items delivered, after tick
    ``k * every`` (where ``run_replicate`` records path ``k``), for ``n`` frames."""
    from endocrine.lab.viewer import Stepper
    s = Stepper(sim, seed)
    out = []
    done = 0
    for k in range(n):
        s.step(k * every + 1 - done)
        done = k * every + 1
        R = s.R
        free = R.item_state == 0
        out.append({"x": R.x.copy(), "y": R.y.copy(), "th": R.th.copy(), "active": R.active.astype(bool).copy(),
                    "items": np.column_stack([R.item_x[free], R.item_y[free]]),
                    "delivered": int(R.counters[s.E.CT_DELIVERED])})
        if s.done:
            break
    return out


def read_trace(path):
    """(header, {robot: [(values, state) per tick]}) of a trace CSV; with a ``replicate`` column
    (third, as ``endocrine run --trace`` writes it) naming a replicate other than 0, the keys are
    (replicate, robot)."""
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows or rows[0][:2] != ["tick", "robot"] or rows[0][-1] != "state":
        raise ValueError(f"{path}: not a trace written by `endocrine run --trace` (header tick,robot,...,state)")
    head, body = rows[0], rows[1:]
    has_rep = len(head) > 3 and head[2] == "replicate"
    data = {}
    for line_no, row in enumerate(body, 2):
        if len(row) != len(head):
            raise ValueError(f"{path}:{line_no}: {len(row)} values, the header has {len(head)}")
        try:
            robot = int(row[1])
            rep = int(row[2]) if has_rep else 0
            vals = [float(v) for v in row[:-1]]
        except ValueError:
            raise ValueError(f"{path}:{line_no}: not a number") from None
        data.setdefault((rep, robot), []).append((vals, row[-1]))
    if {k[0] for k in data} <= {0}:        # replicate 0 alone (or no replicate column): keyed by robot
        data = {k[1]: v for k, v in data.items()}
    return head, data


def _who(key) -> str:
    """'robot 3', or 'replicate 2, robot 3' for a (replicate, robot) key of :func:`read_trace`."""
    return f"replicate {key[0]}, robot {key[1]}" if isinstance(key, tuple) else f"robot {key}"


def _gid(key) -> str:
    return f"rep{key[0]}robot{key[1]}" if isinstance(key, tuple) else f"robot{key}"


#: candidate colours of hormone and output lines (Paul Tol's "muted" and "dark" sets); a figure
#: takes those far from every state colour it shows (see :func:`line_colours`)
LINE_COLOURS = ("#332288", "#882255", "#117733", "#999933", "#661100", "#aa4499", "#44aa99", "#6699cc",
                "#88ccee", "#ddcc77", "#cc6677", "#222255", "#225555", "#666633", "#663333", "#555555")


def _lab(hex_colour):
    import matplotlib.colors as mc
    rgb = np.array(mc.to_rgb(hex_colour))
    rgb = np.where(rgb > 0.04045, ((rgb + 0.055) / 1.055) ** 2.4, rgb / 12.92)
    xyz = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]]) @ rgb
    xyz = xyz / np.array([0.95047, 1.0, 1.08883])
    f = np.where(xyz > 0.008856, np.cbrt(xyz), 7.787 * xyz + 16 / 116)
    return np.array([116 * f[1] - 16, 500 * (f[0] - f[1]), 200 * (f[1] - f[2])])


def line_colours(n: int, avoid) -> list[str]:
    """``n`` line colours, each far (CIE76 distance over 25) from every colour in ``avoid`` (the
    state colours of the figure), the farthest first where too few are far enough.

    >>> from endocrine.style import PALETTE
    >>> line_colours(3, PALETTE[:5])[0] in PALETTE
    False
    """
    avoid = [_lab(c) for c in avoid]
    dist = {c: min((float(np.linalg.norm(_lab(c) - a)) for a in avoid), default=100.0) for c in LINE_COLOURS}
    far = [c for c in LINE_COLOURS if dist[c] > 25]
    rest = sorted((c for c in LINE_COLOURS if c not in far), key=lambda c: -dist[c])
    ordered = far + rest
    return [ordered[k % len(ordered)] for k in range(n)]


def member_label(column: str, members: dict | None) -> str:
    """``food[1]`` as ``food[grass]`` when ``members`` (``{value name: [member names]}``) names
    the family's members; otherwise the column as it is.

    >>> member_label("food[1]", {"food": ["wood", "grass"]}), member_label("food[1]", None)
    ('food[grass]', 'food[1]')
    """
    import re
    m = re.fullmatch(r"(.*)\[(\d+)\]", column)
    if not m or not members:
        return column
    names = members.get(m.group(1).split(":")[-1])
    k = int(m.group(2))
    return f"{m.group(1)}[{names[k]}]" if names and k < len(names) else column


def trace_members(model, areas=None) -> dict:
    """{hormone, memory or derived value: its family's member names} of a model whose
    families name their members, or whose family is the host's ``area`` and ``areas`` (the
    scenario's areas, in order: the simulator's members of it) are given."""
    if model is None:
        return {}
    fams = {f.name: list(f.members) for f in model.families if f.members}
    if areas:
        fams.setdefault("area", list(areas))
    out = {}
    for group in (model.hormones, getattr(model, "memories", []), model.lets):
        for x in group:
            if getattr(x, "family", None) in fams:
                out[x.name] = fams[x.family]
    return out


def _categorical(name, values, profile) -> list | None:
    """The categories of an output drawn as bands (a bool, an int or a family index by the
    host profile, or a few whole values), or None for a quantity drawn as a line."""
    spec = profile.outputs.get(name) if profile is not None else None
    whole = all(float(v).is_integer() for v in values)
    if spec is not None and spec.type == "float":
        return None
    if (spec is not None and whole) or (whole and len(set(values)) <= 8):
        return sorted(set(int(v) for v in values))
    return None


def plot_trace_file(path, out, states=None, profile=None, title=None, xlabel=None, ylabel=None, style=None,
                    model=None, areas=None):
    """One panel of hormones per traced robot, the time in each state shaded in the state's colour
    (from ``states``, the model's state order, as in every other figure; without it, the order in
    which the trace meets them), and a panel of the outputs below it with their units (from
    ``profile``, the model's host profile). Hormones and outputs are drawn in colours far from
    the state colours; a categorical output (a bool, an int, a family index) is drawn as bands,
    one colour a value, not as a line. ``model`` (the traced model) names family members
    (``food[grass]``, not ``food[1]``; ``areas``, the scenario's area names, name the host's
    family ``area``) and the default title."""
    from matplotlib.patches import Patch
    from endocrine.style import SIM_TICK_S, axis_label, colour_of, finish, state_colours, style_context, value_unit
    plt = _mpl()
    head, data = read_trace(path)
    if not data:
        raise ValueError(f"{path}: no rows")
    first = 3 if len(head) > 3 and head[2] == "replicate" else 2
    value_cols = [k for k, h in enumerate(head[:-1]) if k >= first and not h.startswith(("input:", "output:", "memory:", "prev:"))]
    all_out = [k for k, h in enumerate(head[:-1]) if h.startswith("output:")]
    robots = sorted(data)
    seen = list(dict.fromkeys(s for rid in robots for _, s in data[rid]))
    colours = state_colours(list(states) if states else seen)
    shown = [s for s in colours if s in seen] + [s for s in seen if s not in colours]
    members = trace_members(model, areas)
    cats = {}
    for c in all_out:
        vals = [v[c] for rid in robots for v, _ in data[rid]]
        cat = _categorical(head[c][len("output:"):], vals, profile)
        if cat is not None:
            cats[c] = cat
    out_cols = [c for c in all_out if c not in cats]
    kinds = ["hormones", "states"] + [f"cat:{c}" for c in cats] + (["outputs"] if out_cols else [])
    heights = {"hormones": 3.0, "states": 0.32, "outputs": 1.4, **{f"cat:{c}": 0.32 for c in cats}}
    palette = line_colours(len(value_cols) + len(out_cols), [colours[s] for s in shown])
    band_colours = line_colours(max([len(v) for v in cats.values()] + [0]) + len(value_cols) + len(out_cols),
                                [colours[s] for s in shown])[len(value_cols) + len(out_cols):]
    with style_context(style):
        fig, axes = plt.subplots(len(robots) * len(kinds), 1, squeeze=False, sharex=True,
                                 figsize=(10, 0.5 + sum(heights[k] for k in kinds) * len(robots)),
                                 gridspec_kw={"height_ratios": [heights[k] for k in kinds] * len(robots)})
        for n, rid in enumerate(robots):
            panel = {k: axes[n * len(kinds) + i, 0] for i, k in enumerate(kinds)}
            rows = data[rid]
            t = np.array([v[0] for v, _ in rows]) * SIM_TICK_S
            st = [s for _, s in rows]
            strip = panel["states"]
            start = 0
            for k in range(1, len(st) + 1):
                if k == len(st) or st[k] != st[start]:
                    strip.axvspan(t[start], t[min(k, len(t) - 1)], color=colour_of(colours, st[start]), lw=0,
                                  gid=f"state:{st[start]}:{_gid(rid)}:{start}")
                    start = k
            strip.set_yticks([])
            strip.set_ylabel("state", rotation=0, ha="right", va="center", fontsize=8)
            for side in ("left", "right", "top"):
                strip.spines[side].set_visible(False)
            ax = panel["hormones"]
            for j, c in enumerate(value_cols):
                ax.plot(t, [v[c] for v, _ in rows], label=member_label(head[c], members), lw=1.3, color=palette[j])
            for c, values in cats.items():
                name = head[c][len("output:"):]
                band = panel[f"cat:{c}"]
                seq = [int(v[c]) for v, _ in rows]
                fam = model_family(model, profile, name, areas)
                start = 0
                for k in range(1, len(seq) + 1):
                    if k == len(seq) or seq[k] != seq[start]:
                        band.axvspan(t[start], t[min(k, len(t) - 1)], lw=0,
                                     color=band_colours[values.index(seq[start]) % len(band_colours)],
                                     gid=f"output:{name}:{seq[start]}:{_gid(rid)}:{start}")
                        start = k
                band.set_yticks([])
                band.set_ylabel(name, rotation=0, ha="right", va="center", fontsize=8)
                for side in ("left", "right", "top"):
                    band.spines[side].set_visible(False)
                names = [(fam[v] if fam and 0 <= v < len(fam) else str(v)) for v in values]
                band.legend(handles=[Patch(color=band_colours[k % len(band_colours)], label=f"{nm}")
                                     for k, nm in enumerate(names)], loc="upper left", bbox_to_anchor=(1.01, 1.4),
                            fontsize=7, ncol=min(4, len(names)), title=name, title_fontsize=7, frameon=False)
            ax.set_ylabel(f"{_who(rid)}\nhormone level".replace(", robot", ",\nrobot"))
            ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1), fontsize=8, title="hormones", title_fontsize=8)
            if out_cols:
                ao = panel["outputs"]
                units = set()
                for j, c in enumerate(out_cols):
                    name = head[c][len("output:"):]
                    unit = value_unit(profile, name)
                    units.add(unit)
                    ao.plot(t, [v[c] for v, _ in rows], label=axis_label(name, unit), lw=1.1,
                            color=palette[len(value_cols) + j])
                unit = units.pop() if len(units) == 1 else None
                ao.set_ylabel(axis_label("output", unit))
                ao.legend(loc="upper left", bbox_to_anchor=(1.01, 1), fontsize=8, title="outputs", title_fontsize=8)
        axes[-1, 0].set_xlabel("time (s)")
        fig.legend(handles=[Patch(color=colour_of(colours, s), label=s) for s in shown], loc="upper center",
                   ncol=min(len(shown), 8), fontsize=8, title="state", title_fontsize=8, bbox_to_anchor=(0.5, 0.985))
        if any(isinstance(k, tuple) for k in robots):
            reps = sorted({k[0] for k in robots})
            rids = sorted({k[1] for k in robots})
            who = (f"replicates {', '.join(map(str, reps))}, " +
                   (f"robot {rids[0]}" if len(rids) == 1 else f"robots {', '.join(map(str, rids))}"))
        else:
            who = f"robot {robots[0]}" if len(robots) == 1 else f"robots {', '.join(map(str, robots))}"
        default = (f"{model.name}: " if model is not None else "") + f"{who}, hormones and states over time"
        fig.suptitle(title if title is not None else default, y=1.02)
        finish(axes[0, 0], None, None, ylabel)
        finish(axes[-1, 0], None, xlabel, None)
        fig.tight_layout(rect=(0, 0, 1, 0.93))
        fig.savefig(out, dpi=130, bbox_inches="tight", metadata={"Date": None} if str(out).endswith(".svg") else None)
        plt.close(fig)
