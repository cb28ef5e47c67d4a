"""Figures for experiments (matplotlib, PNG or SVG by the file name): box plots per condition,
metrics over time, parameter sweeps (a line with a band for one parameter, a heatmap for two),
the A-test curve. Every function takes ``title``, ``xlabel``, ``ylabel`` (they win over the
defaults) and ``style`` (a matplotlib style name or file, endocrine.style.check_style)."""
from __future__ import annotations

import json
import math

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
    from endocrine.sim.engine.metrics import METRIC_INFO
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


def condition_label(name: str, width: int = 16) -> str:
    r"""A box's tick label: a grid's long condition name ``NAME[a=1,b=2]`` broken into one line
    for its name and one per axis, so that the labels of neighbouring boxes do not overlap.

    >>> condition_label("hibas[gamma_4=0.1,items.respawn=false]")
    'hibas\ngamma_4=0.1\nitems.respawn=false'
    >>> condition_label("speed=20")
    'speed=20'
    """
    import re
    m = re.fullmatch(r"(.*)\[(.*)\]", str(name))
    if len(str(name)) <= width or not m:
        return str(name)
    return "\n".join([m.group(1), *m.group(2).split(",")])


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
        names = {c: condition_label(c) for c in conds}
        longest = max((len(line) for c in conds for line in names[c].split("\n")), default=0)
        per_box = max(1.2, 0.075 * longest + 0.3)      # an 8 pt character is about 0.07 inch wide
        fig, ax = plt.subplots(figsize=(min(16, max(5, per_box * len(conds) * len(sizes) + 2)), 4.5))
        pos, data, labels, colours = [], [], [], []
        for i, n in enumerate(sizes):
            for j, c in enumerate(conds):
                if (c, n) in groups:
                    pos.append(i * (len(conds) + 1) + j)
                    data.append(groups[(c, n)])
                    labels.append(names[c] if len(sizes) == 1 else f"{names[c]}\n{n} robots")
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
#: ``plot --sweep P`` draws one panel per combination of the other axes that vary, up to this
#: many; more is refused with the axes named (pick with --where AXIS=VALUE)
MAX_FACETS = 16


def condition_group(name: str, groups: dict | None = None) -> str:
    """The sweep, grid or condition a stored condition came from: the experiment's own record
    (``groups``, :func:`condition_groups`), else its name (``NAME=VALUE`` of a sweep,
    ``NAME[a=1,b=2]`` of a grid).

    >>> condition_group("th_b=150"), condition_group("g[gamma_A=0.1,robots.count=2]"), condition_group("timer")
    ('th_b', 'g', 'timer')
    """
    import re
    if groups and name in groups:
        return groups[name]
    m = re.fullmatch(r"(.+?)\[.*\]", name) or re.fullmatch(r"(.+)=[^=]*", name)
    return m.group(1) if m else name


def condition_groups(meta: dict) -> dict:
    """{condition: the sweep, grid or condition it came from} from a results database's stored
    experiment ({} when it cannot be read)."""
    try:
        from endocrine.lab.experiment import Experiment
        exp = Experiment.model_validate_json(meta.get("experiment") or "")
    except Exception:          # a database of another version: the names are read instead
        return {}
    out = {c.name: c.name for c in exp.conditions}
    for sw in exp.sweeps:
        out.update({f"{sw.name}={v:g}": sw.name for v in sw.points()})
    for g in exp.grids:
        if g.size() <= 100_000:
            out.update({label: g.name for label, _, _ in g.points()})
    return out


def sweep_rows(store, where: dict | None = None) -> list[dict]:
    """Every replicate of a results database with its parameter values:
    [{condition, group, robots, replicate, params: {...}, final: {...}}]. A swept parameter is in
    ``params`` under its name (``set.KEY`` for a scenario key); ``robots`` is a dimension too,
    and ``group`` (the sweep or grid a condition came from). ``where``: {axis: value} keeps only
    the replicates with those values (:func:`select`)."""
    from endocrine.lab.experiment import stored_json
    with store.reading():
        meta = dict(store.db.execute("SELECT key, value FROM meta").fetchall())
        rows = store.db.execute("SELECT condition, robots, replicate, params, final FROM replicates "
                                "ORDER BY condition, robots, replicate").fetchall()
        groups = condition_groups(meta)
        out = [{"condition": c, "group": condition_group(c, groups), "robots": n, "replicate": k,
                "params": stored_json(p, "params"),
                "final": stored_json(f, "final")} for c, n, k, p, f in rows]
    return select(out, where) if where else out


def axis_name(name: str) -> str:
    """The stored name of an axis as a user writes it: ``robots``, ``group``, a parameter, or a
    scenario key (``robots.count`` or ``set.robots.count``: stored as ``set.robots.count``)."""
    if name in ("robots", "group"):
        return name
    from endocrine.lab.experiment import stored_name
    return stored_name(name)


def shown_axis(name: str) -> str:
    """An axis as a figure shows it: a dotted scenario key as the user writes it and as condition
    names show it (``robots.count``), not its stored ``set.`` form; others unchanged.

    >>> shown_axis("set.robots.count"), shown_axis("set.stop"), shown_axis("gamma_A")
    ('robots.count', 'set.stop', 'gamma_A')
    """
    rest = name[4:] if name.startswith("set.") else ""
    return rest if "." in rest else name


def _value(row: dict, param: str):
    if param in ("robots", "group"):
        return row[param]
    v = row["params"].get(param)
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else v


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, (int, float)) and not isinstance(b, bool):
        return math.isclose(a, float(b), rel_tol=1e-9, abs_tol=1e-12)
    return str(a).lower() == str(b).lower() if isinstance(a, bool) or isinstance(b, bool) else a == b


def select(rows: list[dict], where: dict) -> list[dict]:
    """The rows whose axes have the given values (``{"Th_A": 800, "robots.count": 4}``; a value
    may be text, as ``--where`` gives it); a PlotError names an axis nobody set, or the values it
    takes when none matches."""
    out = rows
    for name, want in where.items():
        key = axis_name(name)
        known = sorted({k for r in rows for k in r["params"]} | {"robots", "group"})
        if not any(_value(r, key) is not None for r in rows):
            raise PlotError(f"--where {name}: no replicate in the database sets '{key}'; the axes it holds are: "
                            + ", ".join(known))
        if isinstance(want, str):
            try:
                want = float(want)
            except ValueError:
                pass
        kept = [r for r in out if _value(r, key) is not None and _same(_value(r, key), want)]
        if not kept:
            values = sorted({_show(_value(r, key)) for r in out if _value(r, key) is not None}, key=natural_key)
            raise PlotError(f"--where {name}={_show(want)}: no replicate has this value; '{key}' takes "
                            + ", ".join(values[:20]) + (" ..." if len(values) > 20 else ""))
        out = kept
    return out


def _show(v) -> str:
    if v is None:
        return "(not set)"
    if isinstance(v, bool):
        return "true" if v else "false"
    return f"{v:g}" if isinstance(v, (int, float)) else str(v)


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


def other_axes(rows: list[dict], shown: tuple) -> dict:
    """{axis: sorted distinct values} of the axes other than ``shown`` that vary among ``rows``
    (a parameter or scenario key that some rows leave unset counts as one more value; the
    sweep or grid a row came from is the axis ``group``)."""
    keys = sorted({k for r in rows for k in r["params"]} | {"robots"})
    out = {}
    for k in keys:
        if k in shown:
            continue
        vals = {_value(r, k) for r in rows}
        if len(vals) > 1:
            out[k] = sorted(vals, key=lambda v: natural_key(_show(v)))
    # the sweep or grid a row came from is an axis only where it would pool: rows with the same
    # values of every other axis from two sweeps (the same parameter swept for two models)
    cells: dict = {}
    for r in rows:
        cells.setdefault(tuple(_value(r, k) for k in list(shown) + list(out)), set()).add(r["group"])
    if "group" not in shown and any(len(g) > 1 for g in cells.values()):
        out["group"] = sorted({r["group"] for r in rows}, key=natural_key)
    return out


def _facet_problem(others: dict, what: str, limit: int | None) -> str:
    listed = "; ".join(f"{k} ({len(v)} values: {', '.join(_show(x) for x in v[:6])}{' ...' if len(v) > 6 else ''})"
                       for k, v in others.items())
    first = next(iter(others))
    example = f"--where {first}={_show(others[first][0])}" if _show(others[first][0]) != "(not set)" else \
        f"--where {first}=VALUE"
    n = math.prod(len(v) for v in others.values())
    why = f"{n:,} panels, more than the {limit} drawn at most" if limit else "they would be pooled"
    return (f"{what}: other axes vary in the data ({listed}): {why}; pick their values with --where AXIS=VALUE "
            f"(repeatable), e.g. {example}")


def sweep_line(rows: list[dict], param: str, metric: str, path, title: str = "", *, xlabel: str | None = None,
               ylabel: str | None = None, style: str | None = None, group: str = "robots",
               max_facets: int = MAX_FACETS) -> list[str]:
    """The median of ``metric`` over the replicates at each value of ``param``, with the
    interquartile range as a band; one line per swarm size (``group``). When other axes vary
    (another parameter or scenario key of a grid, another sweep over the same parameter), one
    panel per combination of their values, each labelled with them; more than ``max_facets``
    panels is a PlotError naming the axes (never a silent pool). Returns the panels' labels."""
    param = axis_name(param)
    have = _swept(rows, param)
    lines_by = None if param in (group, "set.robots.count") else group
    # the swarm size is the robots column and, where a grid or sweep sets it, set.robots.count
    same = ("robots", "set.robots.count") if param in ("robots", "set.robots.count") else ()
    others = other_axes(have, (param,) + same + ((lines_by,) if lines_by else ()))
    facets: dict = {}
    for r in have:
        facets.setdefault(tuple(_value(r, k) for k in others), []).append(r)
    if len(facets) > max_facets:
        raise PlotError(_facet_problem(others, f"--sweep {param}", max_facets))
    keys = sorted(facets, key=lambda t: tuple(natural_key(_show(v)) for v in t))
    labels = [", ".join(f"{shown_axis(k)}={_show(v)}" for k, v in zip(others, key)) for key in keys]
    if lines_by is not None and all(len({r[lines_by] for r in f}) == 1 for f in facets.values()):
        lines_by = None        # one swarm size per panel (its label or title says which): one line
    line_keys = sorted({r[lines_by] for r in have} if lines_by else {None}, key=lambda x: (x is None, x))
    plt = _plt()
    n = len(keys)
    cols = min(n, 4 if n > 4 else n)
    nrows = -(-n // cols)
    with style_context(style):
        fig, axes = plt.subplots(nrows, cols, figsize=(7 if n == 1 else 3.6 * cols + 0.6, 4 if n == 1 else
                                                       3.0 * nrows + 0.8), sharey=True, squeeze=False)
        for a in axes.ravel()[n:]:
            a.remove()
        most = 1
        for ax, key, label in zip(axes.ravel(), keys, labels):
            groups: dict = {}
            for r in facets[key]:
                gk = None if lines_by is None else r[lines_by]
                groups.setdefault(gk, {}).setdefault(_value(r, param), []).append(r["final"][metric])
            for gk in sorted(groups, key=lambda x: (x is None, x)):
                k = line_keys.index(gk)
                xs = sorted(groups[gk])
                ys = [np.asarray(groups[gk][x], float) for x in xs]
                most = max([most] + [len(y) for y in ys])           # replicates behind a point
                med = [float(np.median(y)) for y in ys]
                q1 = [float(np.percentile(y, 25)) for y in ys]
                q3 = [float(np.percentile(y, 75)) for y in ys]
                line = "median" if gk is None else f"{gk} robots"
                ax.plot(xs, med, "o-", ms=3, color=f"C{k % 10}", label=line)
                ax.fill_between(xs, q1, q3, color=f"C{k % 10}", alpha=0.2, lw=0)
            ax.set_xlabel("swarm size (robots)" if param in ("robots", "set.robots.count") else shown_axis(param))
            if n > 1:
                ax.set_title(label, fontsize=8)
            finish(ax, None, xlabel, None)
        for row in axes:
            row[0].set_ylabel(metric_label(metric) if ylabel is None else ylabel)
        from matplotlib.lines import Line2D
        handles = [Line2D([0], [0], color=f"C{k % 10}", marker="o", ms=3,
                          label="median" if gk is None else f"{gk} robots") for k, gk in enumerate(line_keys)]
        axes.ravel()[0].legend(handles=handles, title="median, IQR band" if most > 1 else "one replicate per point",
                               title_fontsize=7, fontsize=7)
        if n == 1:
            axes[0][0].set_title(title, fontsize=10)
        else:
            per = ", ".join(shown_axis(k) for k in others)
            fig.suptitle(f"{title}\n(one panel per {per})" if title else f"one panel per {per}", fontsize=10)
        fig.tight_layout()
        _save(fig, path)
    return labels if n > 1 else [""]


def sweep_grid(rows: list[dict], px: str, py: str, metric: str, robots=None):
    """(x values, y values, median matrix [len(y), len(x)] with NaN where nothing ran). Other
    axes that vary are a PlotError naming them (pick them with --where)."""
    px, py = axis_name(px), axis_name(py)
    have = [r for r in _swept(_swept(rows, px), py)]
    if robots is not None:
        have = [r for r in have if r["robots"] == robots]
        if not have:
            raise PlotError(f"no replicate with {robots} robots sets both '{px}' and '{py}'")
    sizes = {r["robots"] for r in have}
    if "robots" not in (px, py) and "set.robots.count" not in (px, py) and len(sizes) > 1:
        raise PlotError(f"the sweep of '{px}' x '{py}' ran with {len(sizes)} swarm sizes "
                        f"({', '.join(map(str, sorted(sizes, key=lambda s: (s is None, s))))}); choose one with --robots")
    others = other_axes(have, (px, py, "robots") + (("set.robots.count",) if "robots" in (px, py) else ()))
    if others:
        raise PlotError(_facet_problem(others, f"--sweep {px} --sweep {py}", None))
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
    px, py = axis_name(px), axis_name(py)
    xs, ys, z = sweep_grid(rows, px, py, metric, robots)
    plt = _plt()
    with style_context(style):
        fig, ax = plt.subplots(figsize=(max(5, 0.55 * len(xs) + 2.5), max(4, 0.45 * len(ys) + 1.8)))
        im = ax.imshow(z, origin="lower", aspect="auto", cmap="viridis", interpolation="nearest")
        ax.set_xticks(range(len(xs)))
        ax.set_xticklabels([f"{x:g}" for x in xs], rotation=45 if len(xs) > 8 else 0)
        ax.set_yticks(range(len(ys)))
        ax.set_yticklabels([f"{y:g}" for y in ys])
        ax.set_xlabel("swarm size (robots)" if px in ("robots", "set.robots.count") else px)
        ax.set_ylabel("swarm size (robots)" if py in ("robots", "set.robots.count") else py)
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
