"""Figures for experiments (matplotlib, PNG or SVG by the file name): box plots per condition,
metrics over time, parameter sweeps (a line with a band for one parameter, a heatmap for two),
the A-test curve. Every function takes ``title``, ``xlabel``, ``ylabel`` (they win over the
defaults) and ``style`` (a matplotlib style name or file, endocrine.style.check_style)."""
from __future__ import annotations

import json

import numpy as np

from endocrine.style import axis_label, finish, pyplot, style_context


#: box plots of groups of at most this many replicates also draw every replicate as a point
POINTS_UP_TO = 20


class PlotError(ValueError):
    """A figure that cannot be drawn from the data given (a parameter nobody swept)."""


def _plt():
    return pyplot()


def metric_label(metric: str) -> str:
    """The metric with its unit from METRIC_INFO (``target_pct (%)``).

    >>> metric_label("target_pct"), metric_label("energy_efficiency"), metric_label("occupancy:rest")
    ('target_pct (%)', 'energy_efficiency', 'occupancy:rest (share of active robots)')
    """
    from .engine.metrics import METRIC_INFO
    if metric.startswith("occupancy:"):           # sim.engine.metrics.record: robots in it / active robots
        return axis_label(metric, "share of active robots")
    if metric.startswith("time:"):
        return axis_label(metric, "fraction of ticks")
    info = METRIC_INFO.get(metric)
    return axis_label(metric, info[1] if info else None)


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


def default_title(meta: dict, metric: str, kind: str = "box") -> str:
    """A figure's title from a results database's ``meta`` table: the experiment's name and
    what is drawn (never the file's name).

    >>> default_title({"experiment": '{"name": "ch4-sleep", "replicates": 3}'}, "target_pct")
    'ch4-sleep: target_pct per condition'
    >>> default_title({}, "energy", "time")
    'energy over time'
    """
    try:
        name = json.loads(meta.get("experiment") or "{}").get("name") or ""
    except (ValueError, AttributeError):
        name = ""
    what = {"box": f"{metric} per condition", "time": f"{metric} over time",
            "sweep": f"{metric} over the sweep"}.get(kind, metric)
    return f"{name}: {what}" if name else what


def _save(fig, path, dpi=150):
    fig.savefig(path, dpi=dpi, bbox_inches="tight", metadata={"Date": None} if str(path).endswith(".svg") else None)
    _plt().close(fig)


def box_plot(groups: dict, metric: str, path, title: str = "", targets: dict | None = None, *,
             xlabel: str | None = None, ylabel: str | None = None, style: str | None = None):
    """groups: {(condition, robots): [values]}; one box per condition (natural order), grouped by
    swarm size; medians drawn black and thick. targets: {(condition, robots): median % of the item
    target} colours the boxes."""
    plt = _plt()
    conds = sorted(dict.fromkeys(c for c, _ in groups), key=natural_key)
    sizes = sorted({n for _, n in groups}, key=lambda x: (x is None, x))
    with style_context(style):
        fig, ax = plt.subplots(figsize=(min(16, max(5, 1.2 * len(conds) * len(sizes) + 2)), 4.5))
        pos, data, labels, colours = [], [], [], []
        for i, n in enumerate(sizes):
            for j, c in enumerate(conds):
                if (c, n) in groups:
                    pos.append(i * (len(conds) + 1) + j)
                    data.append(groups[(c, n)])
                    labels.append(c if len(sizes) == 1 else f"{c}\n{n} robots")
                    colours.append(target_colour(targets[(c, n)]) if targets else f"C{j % 10}")
        bp = ax.boxplot(data, positions=pos, widths=0.7, patch_artist=True,
                        medianprops={"color": "black", "linewidth": 2.0})
        for patch, col in zip(bp["boxes"], colours):
            patch.set_facecolor(col)
            patch.set_alpha(0.6)
        few = max((len(d) for d in data), default=0) <= POINTS_UP_TO
        if few:                             # a box of a handful of replicates hides them: draw each one
            rng = np.random.default_rng(0)      # a fixed jitter: the same figure every time
            for x, d in zip(pos, data):
                d = np.asarray(d, dtype=float)
                ax.scatter(x + rng.uniform(-0.18, 0.18, len(d)), d, s=18, color="black", zorder=3,
                           edgecolors="white", linewidths=0.5, label="_replicate")
        ax.set_xticks(pos)
        ax.set_xticklabels(labels, fontsize=8, rotation=0 if len(pos) < 7 else 45,
                           ha="center" if len(pos) < 7 else "right")
        ax.set_ylabel(metric_label(metric))
        ax.set_xlabel("condition" if len(sizes) == 1 else "condition and swarm size")
        ax.set_title(title, fontsize=10)
        from matplotlib.lines import Line2D
        handles = [Line2D([0], [0], color="black", lw=2, label="median")]
        if few:
            handles.append(Line2D([0], [0], marker="o", color="black", lw=0, markersize=4, label="one replicate"))
        if targets:
            from matplotlib.patches import Patch
            handles += [Patch(color=target_colour(p), alpha=0.6, label=l) for p, l in
                        ((100, "100% of target"), (90, ">= 90%"), (80, ">= 80%"), (70, ">= 70%"), (0, "< 70%"))]
        ax.legend(handles=handles, fontsize=7, loc="best")
        finish(ax, None, xlabel, ylabel)
        fig.tight_layout()
        _save(fig, path, 110)


def time_series(series: dict, metric: str, path, title: str = "", *, xlabel: str | None = None,
                ylabel: str | None = None, style: str | None = None):
    """series: {(condition, robots): [[{tick, metric...}, ...] per replicate]}; the mean with a
    95% confidence band per condition, over time (s)."""
    plt = _plt()
    from endocrine.style import SIM_TICK_S
    with style_context(style):
        fig, ax = plt.subplots(figsize=(7, 4))
        keys = sorted(series, key=lambda k: (natural_key(k[0]), (k[1] is None, k[1])))
        for k, (c, n) in enumerate(keys):
            reps = series[(c, n)]
            length = min(len(r) for r in reps)
            if length == 0:
                continue
            t = np.array([s["tick"] for s in reps[0][:length]]) * SIM_TICK_S
            v = np.array([[s[metric] for s in r[:length]] for r in reps])
            mean = v.mean(axis=0)
            half = 1.96 * v.std(axis=0, ddof=1) / np.sqrt(len(v)) if len(v) > 1 else np.zeros_like(mean)
            label = c if n is None else f"{c} ({n} robots)"
            ax.plot(t, mean, color=f"C{k % 10}", label=label)
            ax.fill_between(t, mean - half, mean + half, color=f"C{k % 10}", alpha=0.2, lw=0)
        ax.set_xlabel("time (s)")
        ax.set_ylabel(metric_label(metric))
        ax.set_title(title, fontsize=10)
        ax.legend(fontsize=8, title="mean, 95% CI band", title_fontsize=7)
        finish(ax, None, xlabel, ylabel)
        fig.tight_layout()
        _save(fig, path, 110)


def a_test_curve(values, As, baseline, param: str, path, title: str = ""):
    plt = _plt()
    with style_context(None):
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
        _save(fig, path, 110)


# ---- parameter sweeps -----------------------------------------------------------------------
def sweep_rows(store) -> list[dict]:
    """Every replicate of a results database with its parameter values:
    [{condition, robots, replicate, params: {...}, final: {...}}]. A swept parameter is in
    ``params`` under its name (``set.KEY`` for a scenario key); ``robots`` is a dimension too."""
    from .experiment import stored_json
    with store.reading():
        rows = store.db.execute("SELECT condition, robots, replicate, params, final FROM replicates "
                                "ORDER BY condition, robots, replicate").fetchall()
        return [{"condition": c, "robots": n, "replicate": k, "params": stored_json(p, "params"),
                 "final": stored_json(f, "final")} for c, n, k, p, f in rows]


def _value(row: dict, param: str):
    if param == "robots":
        return row["robots"]
    v = row["params"].get(param)
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else v


def _swept(rows, param):
    known = sorted({k for r in rows for k in r["params"]} | {"robots"})
    have = [r for r in rows if _value(r, param) is not None]
    if not have:
        raise PlotError(f"no replicate in the database sets '{param}'; the parameters it holds are: "
                        + ", ".join(known))
    values = {_value(r, param) for r in have}
    if len(values) < 2:
        raise PlotError(f"'{param}' takes only one value ({next(iter(values))}) in the database: nothing swept")
    return have


def sweep_line(rows: list[dict], param: str, metric: str, path, title: str = "", *, xlabel: str | None = None,
               ylabel: str | None = None, style: str | None = None, group: str = "robots"):
    """The median of ``metric`` over the replicates at each value of ``param``, with the
    interquartile range as a band; one line per swarm size (``group``)."""
    have = _swept(rows, param)
    plt = _plt()
    with style_context(style):
        fig, ax = plt.subplots(figsize=(7, 4))
        groups: dict = {}
        for r in have:
            gk = None if param == group else r[group]
            groups.setdefault(gk, {}).setdefault(_value(r, param), []).append(r["final"][metric])
        for k, gk in enumerate(sorted(groups, key=lambda x: (x is None, x))):
            xs = sorted(groups[gk])
            ys = [np.asarray(groups[gk][x], float) for x in xs]
            med = [float(np.median(y)) for y in ys]
            q1 = [float(np.percentile(y, 25)) for y in ys]
            q3 = [float(np.percentile(y, 75)) for y in ys]
            label = "median" if gk is None else f"{gk} robots"
            ax.plot(xs, med, "o-", ms=3, color=f"C{k % 10}", label=label)
            ax.fill_between(xs, q1, q3, color=f"C{k % 10}", alpha=0.2, lw=0)
        ax.set_xlabel("swarm size (robots)" if param == "robots" else param)
        ax.set_ylabel(metric_label(metric))
        ax.set_title(title, fontsize=10)
        ax.legend(title="median, IQR band", title_fontsize=7)
        finish(ax, None, xlabel, ylabel)
        fig.tight_layout()
        _save(fig, path)


def sweep_grid(rows: list[dict], px: str, py: str, metric: str, robots=None):
    """(x values, y values, median matrix [len(y), len(x)] with NaN where nothing ran)."""
    have = [r for r in _swept(_swept(rows, px), py)]
    if robots is not None:
        have = [r for r in have if r["robots"] == robots]
        if not have:
            raise PlotError(f"no replicate with {robots} robots sets both '{px}' and '{py}'")
    sizes = {r["robots"] for r in have}
    if "robots" not in (px, py) and len(sizes) > 1:
        raise PlotError(f"the sweep of '{px}' x '{py}' ran with {len(sizes)} swarm sizes "
                        f"({', '.join(map(str, sorted(sizes, key=lambda s: (s is None, s))))}); choose one with --robots")
    cells: dict = {}
    for r in have:
        cells.setdefault((_value(r, px), _value(r, py)), []).append(r["final"][metric])
    xs = sorted({k[0] for k in cells})
    ys = sorted({k[1] for k in cells})
    z = np.full((len(ys), len(xs)), np.nan)
    for (x, y), v in cells.items():
        z[ys.index(y), xs.index(x)] = float(np.median(v))
    return xs, ys, z


def sweep_heatmap(rows: list[dict], px: str, py: str, metric: str, path, title: str = "", *, robots=None,
                  xlabel: str | None = None, ylabel: str | None = None, style: str | None = None):
    """The median of ``metric`` over the replicates for each pair of values of two parameters."""
    xs, ys, z = sweep_grid(rows, px, py, metric, robots)
    plt = _plt()
    with style_context(style):
        fig, ax = plt.subplots(figsize=(max(5, 0.55 * len(xs) + 2.5), max(4, 0.45 * len(ys) + 1.8)))
        im = ax.imshow(z, origin="lower", aspect="auto", cmap="viridis", interpolation="nearest")
        ax.set_xticks(range(len(xs)))
        ax.set_xticklabels([f"{x:g}" for x in xs], rotation=45 if len(xs) > 8 else 0)
        ax.set_yticks(range(len(ys)))
        ax.set_yticklabels([f"{y:g}" for y in ys])
        ax.set_xlabel("swarm size (robots)" if px == "robots" else px)
        ax.set_ylabel("swarm size (robots)" if py == "robots" else py)
        if z.size <= 150:
            lo, hi = np.nanmin(z), np.nanmax(z)
            for i in range(len(ys)):
                for j in range(len(xs)):
                    if not np.isnan(z[i, j]):
                        dark = hi > lo and (z[i, j] - lo) / (hi - lo) < 0.5
                        ax.text(j, i, f"{z[i, j]:.3g}", ha="center", va="center", fontsize=7,
                                color="white" if dark else "black")
        fig.colorbar(im, ax=ax, label="median " + metric_label(metric))
        ax.set_title(title, fontsize=10)
        finish(ax, None, xlabel, ylabel)
        fig.tight_layout()
        _save(fig, path)
