"""Figures (docs/figures.md): one state colour per state in every figure, labels with units,
sweep plots from a results database, the --title/--xlabel/--ylabel/--style options, the GIF."""
import json
import re

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")
from matplotlib.figure import Figure  # noqa: E402

from conftest import ROOT, run_cli  # noqa: E402
from endocrine.style import PALETTE, StyleError, check_style, state_colours  # noqa: E402

SLEEP = ROOT / "models" / "ch4" / "sleep.endo"
SLEEP_STATES = ["search", "approach", "carry", "retreat", "rest"]




def _hex(rgba) -> str:
    return matplotlib.colors.to_hex(rgba, keep_alpha=False)


def test_state_colours_follow_the_state_order():
    c = state_colours(SLEEP_STATES)
    assert list(c) == SLEEP_STATES
    assert [c[s] for s in SLEEP_STATES] == list(PALETTE[:5])
    assert len(set(c.values())) == 5
    # the colour of a state depends on its place in the model, not on the figure
    assert state_colours(SLEEP_STATES)["rest"] == c["rest"]


def _trace_csv(path, states):
    rows = ["tick,robot,avoidance,hunger,sleep,input:avoiding,output:speed,state"]
    for t in range(40):
        rows.append(f"{t},0,{t * 0.5},{1.0},{t * 0.1},0.0,{20.0 + t},{states[(t // 10) % len(states)]}")
    path.write_text("\n".join(rows) + "\n")


def test_a_state_has_the_same_colour_in_the_graph_and_the_trace_plot(tmp_path, figures):
    import endocrine
    from endocrine.lang.drawing import draw
    from endocrine.lang.profiles import load_profile
    from endocrine.lab.render import plot_trace_file
    res = endocrine.check_file(SLEEP)
    draw(res.graph, tmp_path / "g.svg", "svg", model=res.model, sources=res.sources)
    # the trace meets 'rest' first and 'search' last: the colours must still be the model's
    trace = tmp_path / "t.csv"
    _trace_csv(trace, ["rest", "carry", "search"])
    plot_trace_file(trace, tmp_path / "t.png", states=[s.name for s in res.model.states],
                    profile=load_profile("foraging"))
    graph_fig, trace_fig = figures
    in_graph = {p.get_gid()[len("state:"):]: _hex(p.get_facecolor()) for p in graph_fig.axes[0].patches
                if (p.get_gid() or "").startswith("state:")}
    in_trace = {}
    for ax in trace_fig.axes:
        for p in ax.patches:
            gid = p.get_gid() or ""
            if gid.startswith("state:"):
                in_trace.setdefault(gid.split(":")[1], set()).add(_hex(p.get_facecolor()))
    assert set(in_graph) == set(SLEEP_STATES)
    assert set(in_trace) == {"rest", "carry", "search"}
    for s, cols in in_trace.items():
        assert cols == {in_graph[s]} == {state_colours(SLEEP_STATES)[s]}
    # the graph's SVG carries the ids and the same fill
    svg = (tmp_path / "g.svg").read_text()
    block = svg[svg.index('id="state:rest"'):]
    assert re.search(r"fill:\s*" + state_colours(SLEEP_STATES)["rest"], block[:2000])


def test_trace_plot_units_and_legends(tmp_path, figures):
    from endocrine.lang.profiles import load_profile
    from endocrine.lab.render import plot_trace_file
    trace = tmp_path / "t.csv"
    _trace_csv(trace, ["search", "rest"])
    plot_trace_file(trace, tmp_path / "t.svg", states=SLEEP_STATES, profile=load_profile("foraging"),
                    title="two states", xlabel="seconds")
    (fig,) = figures
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert "output (cm/s)" in labels and any("hormone level" in lab for lab in labels)
    assert fig.axes[-1].get_xlabel() == "seconds"
    assert fig._suptitle.get_text() == "two states"
    legend_texts = [t.get_text() for leg in fig.legends for t in leg.get_texts()]
    assert legend_texts == ["search", "rest"]          # the model's order, only the states met


def test_graph_marks_the_initial_state_and_labels_guards(tmp_path, figures):
    import endocrine
    from endocrine.lang.drawing import draw, guard_labels, to_dot
    res = endocrine.check_file(SLEEP)
    labels = guard_labels(res.model, res.sources)
    assert labels[("state:rest", "state:search")] == "1: sleep < hunger"
    assert labels[("state:search", "state:retreat")] == "1: avoidance > hunger"     # "whenever": tried first
    dot = to_dot(res.graph, model=res.model, sources=res.sources)
    assert '"state:search" [label="search", shape=doublecircle' in dot
    assert '"__start__" -> "state:search"' in dot
    assert 'label="1: sleep < hunger"' in dot
    draw(res.graph, tmp_path / "g.png", "png", model=res.model, sources=res.sources)
    texts = [t.get_text() for t in figures[0].axes[0].texts]
    assert "initial" in texts and "2: item_visible" in texts


def test_graph_cli_title_and_style(tmp_path):
    code, _, err = run_cli("graph", SLEEP, "-o", tmp_path / "g.svg", "--title", "Figure 1", "--style", "ggplot")
    assert code == 0, err
    code, _, err = run_cli("graph", SLEEP, "-o", tmp_path / "g.svg", "--style", "no-such-style")
    assert code == 2 and "--style 'no-such-style' is neither a matplotlib style nor a file" in err
    assert "ggplot" in err                             # the names it could have been


def test_check_style(tmp_path):
    assert check_style("ggplot") == "ggplot" and check_style(None) is None
    good = tmp_path / "paper.mplstyle"
    good.write_text("font.size: 8\naxes.grid: True\n")
    assert check_style(str(good)) == str(good)
    with pytest.raises(StyleError, match="no such style file"):
        check_style(str(tmp_path / "missing.mplstyle"))


# ---- results databases -----------------------------------------------------------------------
def _database(path, cells, replicates=4, robots=(10,)):
    """A results database holding condition x robots x replicate rows with the given params and a
    metric that depends on them (no simulation: the store is written directly)."""
    from endocrine.lab.experiment import Job, Store
    store = Store(path)
    for name, params in cells:
        for n in robots:
            for k in range(replicates):
                value = sum(params.values()) + k + n / 100
                job = Job(json.dumps([name, n, k]), name, "m.endo", "ch4/octagon", n, None,
                          tuple(sorted(params.items())), k, 0)
                store.write(job, {"robots": n, "final": {"items_delivered": value, "target_pct": value},
                                  "seconds": 0.0, "robot_ticks": 0}, samples=False)
    store.db.close()
    return path


def test_sweep_line_median_and_iqr(tmp_path, figures):
    db = _database(tmp_path / "r.sqlite", [(f"speed={v}", {"speed": v}) for v in (20, 5, 100)],
                   robots=(5, 10))
    code, _, err = run_cli("plot", db, "--metric", "target_pct", "--sweep", "speed", "-o", tmp_path / "s.png",
                           "--title", "A sweep")
    assert code == 0, err
    ax = figures[0].axes[0]
    assert ax.get_xlabel() == "speed" and ax.get_ylabel() == "target_pct (%)" and ax.get_title() == "A sweep"
    lines = ax.get_lines()
    assert [line.get_label() for line in lines] == ["5 robots", "10 robots"]
    xs, ys = lines[1].get_data()
    assert list(xs) == [5, 20, 100]                                    # numeric order
    assert list(ys) == [5 + 1.5 + 0.1, 20 + 1.5 + 0.1, 100 + 1.5 + 0.1]  # medians of k = 0..3
    assert len(ax.collections) == 2                                   # one IQR band per line


def test_sweep_heatmap_axes_carry_the_parameter_names(tmp_path, figures):
    cells = [(f"a={a},b={b}", {"alpha": a, "beta": b}) for a in (1, 2, 3) for b in (10, 20)]
    db = _database(tmp_path / "r.sqlite", cells)
    code, _, err = run_cli("plot", db, "--metric", "items_delivered", "--sweep", "alpha", "--sweep", "beta",
                           "-o", tmp_path / "h.svg")
    assert code == 0, err
    fig = figures[0]
    ax = fig.axes[0]
    assert ax.get_xlabel() == "alpha" and ax.get_ylabel() == "beta"
    assert [t.get_text() for t in ax.get_xticklabels()] == ["1", "2", "3"]
    assert [t.get_text() for t in ax.get_yticklabels()] == ["10", "20"]
    z = ax.images[0].get_array()
    assert z.shape == (2, 3) and z[1, 2] == pytest.approx(3 + 20 + 1.5 + 0.1)
    assert fig.axes[1].get_ylabel() == "median items_delivered (items)"      # the colour bar


def test_sweep_errors_are_clear(tmp_path):
    db = _database(tmp_path / "r.sqlite", [(f"speed={v}", {"speed": v}) for v in (20, 40)], robots=(5, 10))
    code, _, err = run_cli("plot", db, "--metric", "target_pct", "--sweep", "sped", "-o", tmp_path / "x.png")
    assert code == 1 and "no replicate in the database sets 'sped'" in err and "speed" in err
    code, _, err = run_cli("plot", db, "--metric", "target_pct", "--sweep", "speed", "--sweep", "robots",
                           "-o", tmp_path / "x.png")
    assert code == 0, err
    code, _, err = run_cli("plot", db, "--sweep", "a", "--sweep", "b", "--sweep", "c", "-o", tmp_path / "x.png")
    assert code == 2 and "not more" in err
    code, _, err = run_cli("plot", db, "--metric", "target_pct", "--style", "nope", "-o", tmp_path / "x.png")
    assert code == 2 and "--style 'nope'" in err
    code, _, err = run_cli("plot", db, "--metric", "target_pct", "-o", tmp_path / "x.txt")
    assert code == 2 and ".png, .svg or .pdf" in err


def test_box_plot_medians_labels_and_order(tmp_path, figures):
    db = _database(tmp_path / "r.sqlite", [(f"speed={v}", {"speed": v}) for v in (100, 20, 3)])
    code, _, err = run_cli("plot", db, "--metric", "target_pct", "-o", tmp_path / "b.png", "--ylabel", "reached")
    assert code == 0, err
    ax = figures[0].axes[0]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["speed=3", "speed=20", "speed=100"]
    assert ax.get_ylabel() == "reached"
    medians = [line for line in ax.get_lines() if line.get_color() == "black" and line.get_linewidth() == 2.0]
    assert len(medians) == 3
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["median", "one replicate"]
    # 4 replicates a box: each one drawn as a point over its box, at its value
    points = np.concatenate([c.get_offsets() for c in ax.collections])
    assert len(points) == 12
    ticks = sorted(ax.get_xticks())
    for x, y in points:
        k = int(np.argmin([abs(x - t) for t in ticks]))
        assert abs(x - ticks[k]) < 0.25
        speed = (3, 20, 100)[k]
        assert round(y - speed - 0.1) in range(4)           # the metric: speed + replicate + 10/100
    # the default title names what is drawn, not the database file ("r")
    assert ax.get_title() == "target_pct per condition"


def test_box_plot_of_a_grid_breaks_long_names_and_no_labels_overlap(tmp_path, figures):
    """A grid's condition names (`hibas[gamma_4=0.1,items.respawn=false]`) are long: each tick
    label is broken into the name and one line per axis, and no two tick labels overlap."""
    import itertools
    cells = [(f"hibas[gamma_4={g},items.respawn={r}]", {"gamma_4": g}) for g in (0.1, 0.4)
             for r in ("false", "true")]
    for robots in ((14,), (5, 14)):
        db = _database(tmp_path / f"g{len(robots)}.sqlite", cells, replicates=2, robots=robots)
        code, _, err = run_cli("plot", db, "--metric", "target_pct", "-o", tmp_path / "g.png")
        assert code == 0, err
        fig = figures[-1]
        ticks = fig.axes[0].get_xticklabels()
        assert len(ticks) == 4 * len(robots)
        assert ticks[0].get_text().startswith("hibas\ngamma_4=0.1\nitems.respawn=false")
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        renderer = FigureCanvasAgg(fig).get_renderer()       # the saved figure's canvas is closed
        boxes = [t.get_window_extent(renderer) for t in ticks]
        for (a, ta), (b, tb) in itertools.combinations(zip(boxes, ticks), 2):
            assert not a.overlaps(b), (ta.get_text(), tb.get_text())


def test_stats_table_columns_fit_a_grids_long_names(tmp_path):
    """`stats` on a grid: the header's columns line up with the rows whatever the names' length."""
    import re
    cells = [(f"hibas[gamma_4={g},items.respawn=false]", {"gamma_4": g}) for g in (0.1, 0.4)]
    db = _database(tmp_path / "g.sqlite", cells, replicates=3, robots=(14,))
    code, out, err = run_cli("stats", db, "--metric", "target_pct")
    assert code == 0, err
    header, row = [line for line in out.splitlines() if line.strip()][:2]
    a, b = cells[0][0], cells[1][0]
    assert row.index(b) == header.index(" b ") + 1                    # b's name under its header
    values = list(re.finditer(r"\S+", row[row.index(b) + len(b):]))  # median a, median b, p, A, ...
    end_a = row.index(b) + len(b) + values[0].end()
    end_b = row.index(b) + len(b) + values[1].end()
    assert end_a == header.index("median a") + len("median a")         # right-aligned under theirs
    assert end_b == header.index("median b") + len("median b")
    assert row.index(a) == header.index(" a ") + 1


def test_sweep_panels_name_a_scenario_key_as_the_user_writes_it(tmp_path, figures):
    """A grid over gamma_4 x the scenario key items.respawn: the panels and the title say
    `items.respawn=...` (as the condition names and --where do), not the stored `set.` form."""
    cells = [(f"hibas[gamma_4={g},items.respawn={r}]", {"gamma_4": g, "set.items.respawn": r})
             for g in (0.1, 0.4) for r in (0, 1)]
    db = _database(tmp_path / "g.sqlite", cells, replicates=2, robots=(14,))
    code, _, err = run_cli("plot", db, "--metric", "target_pct", "--sweep", "gamma_4", "-o", tmp_path / "s.png")
    assert code == 0, err
    fig = figures[-1]
    assert [ax.get_title() for ax in fig.axes] == ["items.respawn=0", "items.respawn=1"]
    assert fig._suptitle.get_text().endswith("(one panel per items.respawn)")
    assert "set." not in fig._suptitle.get_text()


def test_default_titles_come_from_the_experiment(tmp_path, figures):
    db = _database(tmp_path / "results.sqlite", [("a", {"speed": 1}), ("b", {"speed": 2})], replicates=30)
    import sqlite3
    con = sqlite3.connect(db)
    con.execute("INSERT INTO meta VALUES ('experiment', ?)", (json.dumps({"name": "speeds", "replicates": 30}),))
    con.commit()
    con.close()
    for args, title in ([[], "speeds: target_pct per condition"],
                        [["--sweep", "speed"], "speeds: target_pct over the sweep"]):
        code, _, err = run_cli("plot", db, "--metric", "target_pct", "-o", tmp_path / "b.png", *args)
        assert code == 0, err
        assert figures[-1].axes[0].get_title() == title
    # 30 replicates a box: the box alone, no points
    code, _, err = run_cli("plot", db, "--metric", "target_pct", "-o", tmp_path / "c.png")
    ax = figures[-1].axes[0]
    assert not any(len(c.get_offsets()) for c in ax.collections)
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["median"]


def test_gif_render_has_a_legend_and_the_state_colours(tmp_path, monkeypatch):
    from PIL import Image
    import matplotlib.pyplot as plt
    closed, close = [], plt.close
    monkeypatch.setattr(plt, "close", lambda fig=None: (closed.append(fig), close(fig)))
    gif = tmp_path / "a.gif"
    code, _, err = run_cli("run", SLEEP, "--scenario", "ch4/octagon", "--ticks", "300", "--render", gif,
                           "--render-every", "20")
    assert code == 0, err
    assert "rendering 15 frames, one every 20 ticks" in err          # not a terminal: one line
    im = Image.open(gif)
    assert im.n_frames == 15                                         # ticks 0, 20, ..., 280
    legend = [f for f in closed if isinstance(f, Figure)][-1].axes[0].get_legend()
    assert [t.get_text() for t in legend.get_texts()] == SLEEP_STATES + ["free item", "heading"]
    # every state colour survives the GIF's palette
    pal = np.array(im.getpalette()[:768]).reshape(-1, 3)
    for colour in state_colours(SLEEP_STATES).values():
        rgb = np.array(matplotlib.colors.to_rgb(colour)) * 255
        assert np.abs(pal - rgb).sum(axis=1).min() < 24, colour


def test_the_viewer_uses_the_same_state_colours():
    html = (ROOT / "endocrine" / "lab" / "viewer.html").read_text()
    line = next(line for line in html.splitlines() if line.startswith("const PALETTE = ["))
    assert re.findall(r'"(#[0-9a-f]{6})"', line) == list(PALETTE)


def test_the_figure_modules_examples_run():
    """The docstring examples of the simulator's figure modules (sim/ is outside the doctest paths)."""
    import doctest

    import endocrine.lab.plots
    import endocrine.lab.render
    for mod in (endocrine.lab.plots, endocrine.lab.render):
        res = doctest.testmod(mod)
        assert res.attempted > 0 and res.failed == 0, mod.__name__


# ---- issue 25: figures fit for a paper ----------------------------------------------------------
AMALGAMATION = ROOT / "models" / "ch6" / "amalgamation.endo"


def _lab(hex_colour, alpha=1.0):
    """CIE L*a*b* (D65) of a colour laid over white with ``alpha``."""
    rgb = alpha * np.array(matplotlib.colors.to_rgb(hex_colour)) + (1 - alpha)
    rgb = np.where(rgb > 0.04045, ((rgb + 0.055) / 1.055) ** 2.4, rgb / 12.92)
    xyz = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]]) @ rgb
    f = lambda t: np.where(t > 0.008856, np.cbrt(t), 7.787 * t + 16 / 116)   # noqa: E731
    x, y, z = f(xyz / np.array([0.95047, 1.0, 1.08883]))
    return np.array([116 * y - 16, 500 * (x - y), 200 * (y - z)])


def _delta_e(a, b, alpha=1.0) -> float:
    return float(np.linalg.norm(_lab(a, alpha) - _lab(b, alpha)))


def test_the_first_six_state_colours_are_far_apart():
    """No two of a six-state model's colours are alike (CIE76 distance over 30; the old sixth,
    sky blue, was 26 from the first's blue)."""
    import itertools
    assert min(_delta_e(a, b) for a, b in itertools.combinations(PALETTE[:6], 2)) > 30


def test_chapter6_amalgamation_graph_is_legible(tmp_path, figures):
    """The largest model shipped: guard labels whole (wrapped, never cut), none overlapping
    another or a node, the `when false` transitions left out and said so in the legend, a
    legend of node kinds and edges, the states' fills far apart."""
    import itertools
    import endocrine
    from endocrine.lang.drawing import STATE_ALPHA, disabled_transitions, draw, guard_labels, label_boxes
    res = endocrine.check_file(AMALGAMATION)
    off = disabled_transitions(res.model)
    assert ("carry", "search") in off and ("rest", "search") in off and len(off) == 3
    draw(res.graph, tmp_path / "g.png", "png", model=res.model, sources=res.sources)
    fig = figures[-1]
    ax = fig.axes[0]
    boxes = label_boxes(fig)
    texts = [t for t, _ in boxes]
    pairs = {(t.src, t.dst) for t in res.model.transitions if (t.src, t.dst) not in off}
    assert len(boxes) == len(guard_labels(res.model, res.sources)) == len(pairs) == 11
    assert not any("..." in t for t in texts)                       # not truncated
    assert not any(re.search(r"\d: false\b", t) for t in texts)     # `when false` not drawn
    flat = " ".join(" ".join(t.split()) for t in texts)
    from endocrine.lang.drawing import _span_text
    for t in res.model.transitions:
        if (t.src, t.dst) not in off:
            assert " ".join(_span_text(t.guard.span, res.sources).split()) in flat
    for (ta, a), (tb, b) in itertools.combinations(boxes, 2):         # no two labels overlap
        assert not a.overlaps(b), (ta, tb)
    renderer = fig.canvas.get_renderer()
    nodes = [p.get_window_extent(renderer) for p in ax.patches if p.get_zorder() >= 3]
    for t, b in boxes:                                                # nor a label a node
        assert not any(b.overlaps(n) for n in nodes), t
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    for entry in ("host input", "hormone", "derived value", "memory", "message", "output", "stimulus",
                  "inhibitor", "previous tick", "transition (n: the order tried)"):
        assert entry in legend
    assert "3 transitions 'when false' (disabled by an override): not drawn" in legend
    fills = [_hex(p.get_facecolor()) for p in ax.patches if (p.get_gid() or "").startswith("state:")]
    assert len(fills) == 6
    assert min(_delta_e(a, b, STATE_ALPHA) for a, b in itertools.combinations(fills, 2)) > 20


def test_trace_plot_colours_title_members_and_a_categorical_output(tmp_path, figures):
    """Hormone lines in colours far from the state colours; a title from the model (not the CSV's
    name); family members by their names; a categorical output (the area chosen) as bands."""
    import itertools
    import endocrine
    from endocrine.lab.render import plot_trace_file
    res = endocrine.check_file(ROOT / "models" / "ch5" / "hibas.endo")
    states = [s.name for s in res.model.states]
    trace = tmp_path / "trace_0.csv"
    rows = ["tick,robot,food[0],food[1],preference[0],preference[1],collision_h,output:target_area,state"]
    for t in range(60):
        rows.append(f"{t},0,{t},{60 - t},{t / 2},{30 - t / 2},1.0,{(t // 20) % 2},{states[(t // 15) % 4]}")
    trace.write_text("\n".join(rows) + "\n")
    plot_trace_file(trace, tmp_path / "t.png", states=states, profile=res.profile, model=res.model,
                    areas=["grass", "wood"])
    fig = figures[-1]
    assert fig._suptitle.get_text() == "hibas: robot 0, hormones and states over time"
    assert "trace_0" not in fig._suptitle.get_text()
    hormones = fig.axes[0]
    names = [line.get_label() for line in hormones.get_lines()]
    assert names == ["food[grass]", "food[wood]", "preference[grass]", "preference[wood]", "collision_h"]
    shown = {state_colours(states)[s] for s in states[:4]}
    for line, s in itertools.product(hormones.get_lines(), shown):
        assert _delta_e(_hex(line.get_color()), s) > 25, (line.get_label(), s)
    assert len({_hex(line.get_color()) for line in hormones.get_lines()}) == 5
    # the area chosen: bands, one colour a value, no 0/0.5/1 line
    band = next(ax for ax in fig.axes if ax.get_ylabel() == "target_area")
    assert not band.get_lines()
    spans = [p.get_gid() for p in band.patches if (p.get_gid() or "").startswith("output:target_area:")]
    assert [g.split(":")[2] for g in spans] == ["0", "1", "0"]
    assert [t.get_text() for t in band.get_legend().get_texts()] == ["grass", "wood"]
    assert not any(ax.get_ylabel().startswith("output") for ax in fig.axes)   # no outputs panel left


def test_gif_frames_show_pickups_headings_and_the_nest_inside_the_arena(tmp_path, figures):
    """The GIF's frames are the replicate's: the robots where its paths have them, each with its
    heading, and the free items of that moment (items picked up disappear); the nest rectangle
    is clipped to the octagon (its corners lie outside the walls)."""
    import endocrine
    from matplotlib.path import Path as MPath
    from endocrine.lab.render import draw_arena, gif_frames
    from endocrine.sim.runner import Simulation
    from endocrine.sim.scenario import load
    ctl = endocrine.compile_model(SLEEP, checked=True)
    sim = Simulation(ctl, load("ch4/octagon"), ticks=1500)
    r = sim.run_replicate(0, 3, path_every=50)
    frames = [k for k in range(r.paths.shape[0]) if not np.all(np.isnan(r.paths[k, :, 0]))]
    views = gif_frames(sim, 3, 50, len(frames))
    assert len(views) == len(frames) == 30
    for k, v in zip(frames, views):
        xs = np.where(v["active"], v["x"], np.nan)
        assert np.allclose(xs, r.paths[k, :, 0], equal_nan=True)
        assert len(v["th"]) == len(xs) and np.all(np.isfinite(v["th"][v["active"]]))
    n_items = [len(v["items"]) for v in views]
    delivered = [v["delivered"] for v in views]
    assert delivered[-1] == r.delivered > 0
    assert n_items[0] > n_items[-1] and all(a >= b for a, b in zip(n_items, n_items[1:]))
    assert n_items[0] - n_items[-1] >= delivered[-1]
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots()
    draw_arena(ax, sim)
    nest = next(p for p in ax.patches if p.get_gid() == "region:nest")
    clip = nest.get_clip_path()
    assert clip is not None
    x0, y0, x1, y1 = next(reg.rect for reg in sim.scenario.regions if reg.name == "nest")
    outside = [c for c in ((x0, y1), (x1, y1)) if not MPath(sim.boundary).contains_point(c)]
    assert outside                                  # the rectangle does reach past the walls ...
    poly = ax.transData.inverted().transform(clip.get_fully_transformed_path().vertices)
    assert np.allclose(poly[:len(sim.boundary)], sim.boundary, atol=1e-6)       # ... and is clipped to them
    plt.close(fig)


def test_the_viewer_draws_hormones_in_the_line_colours():
    from endocrine.lab.render import LINE_COLOURS
    html = (ROOT / "endocrine" / "lab" / "viewer.html").read_text()
    line = next(line for line in html.splitlines() if line.startswith("const LINES = ["))
    assert re.findall(r'"(#[0-9a-f]{6})"', line) == list(LINE_COLOURS)


def test_sweep_legend_names_a_band_only_where_there_is_one(tmp_path, figures):
    points = [(f"speed={v}", {"speed": v}) for v in (5, 20)]
    for reps, title in ((1, "one replicate per point"), (3, "median, IQR band")):
        figures.clear()
        db = _database(tmp_path / f"r{reps}.sqlite", points, replicates=reps)
        code, _, err = run_cli("plot", db, "--metric", "target_pct", "--sweep", "speed", "-o", tmp_path / f"s{reps}.png")
        assert code == 0, err
        assert figures[0].axes[0].get_legend().get_title().get_text() == title
