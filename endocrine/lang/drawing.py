"""Pictures of a model's hormone network: DOT text (for Graphviz users), and SVG / PNG drawn
with matplotlib (no Graphviz binary needed).

Nodes are laid out in layers from the host's inputs (left) through derived values and
hormones to memories, outputs and messages, with the state machine on the right. Stimulus
edges are green arrows, inhibitor edges red with a bar, previous-tick edges dashed, and
guard dependencies dotted grey. Given the model, each transition carries its guard (in the
order the transitions are tried), the initial state has a double ring and a start arrow, and
every state is filled with its colour from :func:`endocrine.style.state_colours` (the colour it
has in every trace plot and render).
"""
from __future__ import annotations

import math
from pathlib import Path

import networkx as nx

from endocrine.lang.graph import node_id

KIND_STYLE = {
    "input": ("#e8eef7", "#4a6fa5", "box"),
    "param": ("#f4f4f4", "#999999", "box"),
    "hormone": ("#fde9d9", "#c0504d", "ellipse"),
    "let": ("#eaf1dd", "#77933c", "box"),
    "memory": ("#e5dfec", "#8064a2", "box"),
    "emit": ("#daeef3", "#31859c", "cds"),
    "output": ("#fff2cc", "#b8860b", "box"),
    "state": ("#ffffff", "#333333", "circle"),
}
EDGE_STYLE = {  # role -> (colour, arrow)
    "stimulus": ("#2e7d32", "normal"),
    "inhibitor": ("#c62828", "tee"),
}


def _label(g, n) -> str:
    d = g.nodes[n]
    name = ("msg:" if d["kind"] == "emit" else "") + d["name"]
    return f"{name}[{d['family']}]" if d.get("family") else name


def disabled(t) -> bool:
    """A transition that can never fire: its guard is the literal ``false`` (what ``override
    A -> B when false`` leaves of an imported transition)."""
    from endocrine.lang import ir
    return isinstance(t.guard, ir.BoolConst) and not t.guard.value


def disabled_transitions(model) -> list[tuple[str, str]]:
    """(src, dst) of the model's transitions that can never fire, in the model's order."""
    return [(t.src, t.dst) for t in (model.transitions if model is not None else []) if disabled(t)]


def guard_labels(model, sources: dict | None, width: int = 30) -> dict[tuple[str, str], str]:
    """{(src node, dst node): the guards of its transitions, numbered in the order they are
    tried from ``src``} from the model's source text (the IR's spans). A long guard is wrapped
    at ``width`` characters, never cut; a transition that can never fire (``when false``) is
    left out, and the others are numbered without it (it is never taken, so the order of the
    rest is unchanged)."""
    import textwrap
    if model is None:
        return {}
    out: dict = {}
    order: dict = {}
    for t in model.transitions:
        if disabled(t):
            continue
        text = _span_text(t.guard.span, sources or {}) or "..."
        text = " ".join(text.split())
        order[t.src] = order.get(t.src, 0) + 1
        key = (node_id("state", t.src), node_id("state", t.dst))
        lines = textwrap.wrap(f"{order[t.src]}: {text}", width, subsequent_indent="   ", break_long_words=False) or [text]
        out.setdefault(key, []).append("\n".join(lines))
    return {k: "\n".join(v) for k, v in out.items()}


def _span_text(span, sources: dict) -> str | None:
    text = sources.get(span.file) if span is not None else None
    if text is None:
        return None
    lines = text.splitlines()
    if not (1 <= span.line <= span.end_line <= len(lines)):
        return None
    if span.line == span.end_line:
        return lines[span.line - 1][span.col - 1:span.end_col - 1]
    part = [lines[span.line - 1][span.col - 1:]] + lines[span.line:span.end_line - 1] + \
        [lines[span.end_line - 1][:span.end_col - 1]]
    return " ".join(part)


def state_fill(g: nx.DiGraph) -> dict[str, str]:
    """{state node: colour}, from the state order of the model (the graph keeps it)."""
    from endocrine.style import state_colours
    names = [d["name"] for _, d in g.nodes(data=True) if d["kind"] == "state"]
    colours = state_colours(names)
    return {node_id("state", n): c for n, c in colours.items()}


def _visible(g: nx.DiGraph, params: bool) -> nx.DiGraph:
    keep = [n for n, d in g.nodes(data=True) if params or d["kind"] != "param"]
    return g.subgraph(keep)


def to_dot(g: nx.DiGraph, params: bool = False, model=None, sources: dict | None = None) -> str:
    g = _visible(g, params)
    guards = guard_labels(model, sources)
    fills = state_fill(g)
    initial = node_id("state", model.initial) if model is not None and model.initial else None
    q = lambda s: '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'
    lines = [f"digraph {q(g.graph.get('name', 'model'))} {{", "  rankdir=LR;",
             '  node [fontname="Helvetica", fontsize=11];', '  edge [fontname="Helvetica", fontsize=9];']
    states = [n for n, d in g.nodes(data=True) if d["kind"] == "state"]
    for n, d in g.nodes(data=True):
        if d["kind"] == "state":
            continue
        fill, line, shape = KIND_STYLE[d["kind"]]
        lines.append(f"  {q(n)} [label={q(_label(g, n))}, shape={shape}, style=filled, "
                     f"fillcolor={q(fill)}, color={q(line)}];")
    if states:
        lines.append('  subgraph cluster_states { label="state machine"; style=rounded; color="#999999";')
        for n in states:
            shape = "doublecircle" if n == initial else "circle"
            lines.append(f"    {q(n)} [label={q(_label(g, n))}, shape={shape}, style=filled, "
                         f"fillcolor={q(fills[n] + '55')}];")
        if initial in g:
            lines.append('    "__start__" [shape=point, width=0.12, label=""];')
            lines.append(f'    "__start__" -> {q(initial)} [label="initial"];')
        lines.append("  }")
    off = {(node_id("state", a), node_id("state", b)) for a, b in disabled_transitions(model)}
    for u, v, d in g.edges(data=True):
        attrs = []
        if d["role"] == "transition" and (u, v) in off and (u, v) not in guards:
            continue                        # only `when false` between them: never taken, not drawn
        colour, head = EDGE_STYLE.get(d["role"], ("#555555", "normal"))
        if d["role"] in ("guard", "entry", "state", "condition", "range", "init"):
            colour, head = "#9e9e9e", "normal"
            attrs.append("style=dotted")
        elif d["timing"] == "prev":
            attrs.append("style=dashed")
        if d["role"] == "transition":
            colour = "#333333"
            attrs.append("penwidth=1.5")
        attrs += [f"color={q(colour)}", f"arrowhead={head}"]
        if d["role"] in ("stimulus", "inhibitor", "message"):
            attrs.append(f"label={q(d['role'])}")
        if d["role"] == "transition" and (u, v) in guards:
            attrs.append("label=" + q(guards[(u, v)]).replace("\n", "\\n"))
        lines.append(f"  {q(u)} -> {q(v)} [{', '.join(attrs)}];")
    lines.append("}")
    return "\n".join(lines) + "\n"


def _layers(g: nx.DiGraph) -> dict[str, int]:
    """Column per node: longest path from the inputs over non-state nodes, states last."""
    values = [n for n, d in g.nodes(data=True) if d["kind"] != "state"]
    sub = nx.DiGraph()
    sub.add_nodes_from(values)
    same = [(u, v) for u, v, d in g.edges(data=True) if u in sub and v in sub and d["timing"] == "same" and u != v]
    sub.add_edges_from(same)
    # previous-tick edges also order the columns where they do not close a cycle
    for u, v, d in g.edges(data=True):
        if u in sub and v in sub and u != v and d["timing"] == "prev" and not sub.has_edge(u, v) \
                and not nx.has_path(sub, v, u):
            sub.add_edge(u, v)
    # break any remaining cycles (cannot happen in a checked model, but drawings of broken
    # models should still come out)
    while True:
        try:
            cyc = nx.find_cycle(sub)
            sub.remove_edge(*cyc[-1][:2])
        except nx.NetworkXNoCycle:
            break
    layer: dict[str, int] = {}
    for n in nx.topological_sort(sub):
        kind = g.nodes[n]["kind"]
        preds = [layer[p] + 1 for p in sub.predecessors(n)]
        base = 0 if kind in ("input", "param") else 1
        layer[n] = max([base] + preds)
    last = max(layer.values(), default=0)
    for n in values:
        if g.nodes[n]["kind"] in ("output", "emit", "memory"):
            layer[n] = max(layer[n], last if g.nodes[n]["kind"] != "memory" else layer[n])
    top = max(layer.values(), default=0) + 1
    for n, d in g.nodes(data=True):
        if d["kind"] == "state":
            layer[n] = top
    return layer


def draw(g: nx.DiGraph, path: str | Path, fmt: str, params: bool = False, title: str | None = None,
         dpi: int = 150, model=None, sources: dict | None = None, style: str | None = None) -> None:
    """Draw the network to ``path`` (a file name or a binary file object) as ``svg``, ``png`` or
    ``pdf``; ``model`` and ``sources`` (a CheckResult's) add the guards and mark the initial state.
    A figure of its own, outside pyplot: the backend of a notebook or a program is left as it is."""
    from endocrine.style import style_context
    with style_context(style):
        _draw(g, path, fmt, params, title, dpi, model, sources)


def _draw(g, path, fmt, params, title, dpi, model, sources) -> None:
    from matplotlib.figure import Figure
    from matplotlib.patches import FancyArrowPatch, FancyBboxPatch, Circle

    g = _visible(g, params)
    guards = guard_labels(model, sources)
    never = {(node_id("state", a), node_id("state", b)) for a, b in disabled_transitions(model)}
    fills = state_fill(g)
    initial = node_id("state", model.initial) if model is not None and model.initial else None
    layer = _layers(g)
    cols: dict[int, list[str]] = {}
    order = {n: i for i, n in enumerate(g.nodes)}
    for n, l in sorted(layer.items(), key=lambda kv: (kv[1], order[kv[0]])):
        cols.setdefault(l, []).append(n)
    nrow = max((len(v) for v in cols.values()), default=1)
    xgap, ygap = 3.2, 1.3
    pos = {}
    for c, nodes in cols.items():
        states = g.nodes[nodes[0]]["kind"] == "state"
        if states and len(nodes) > 2:   # the state machine as a ring
            r = max(2.0, 0.85 * len(nodes)) if guards else max(1.2, 0.45 * len(nodes))
            cx, cy = c * xgap + r * 0.6, -(nrow - 1) * ygap / 2
            for i, n in enumerate(nodes):
                a = math.pi / 2 - 2 * math.pi * i / len(nodes)
                pos[n] = (cx + r * math.cos(a), cy + r * math.sin(a))
            continue
        off = (nrow - len(nodes)) * ygap / 2
        for i, n in enumerate(nodes):
            pos[n] = (c * xgap, -(off + i * ygap))
    xs = [p[0] for p in pos.values()] or [0]
    ys = [p[1] for p in pos.values()] or [0]
    w = max(6.0, (max(xs) - min(xs)) * 0.9 + 3.5)
    h = max(3.5, (max(ys) - min(ys)) * 0.75 + 2.5)
    fig = Figure(figsize=(w, h))
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    FigureCanvasAgg(fig)                    # a renderer, to measure the guard labels
    ax = fig.subplots()
    ax.set_aspect("equal")
    ax.axis("off")
    boxes = {}
    for n, (x, y) in pos.items():
        d = g.nodes[n]
        fill, line, shape = KIND_STYLE[d["kind"]]
        label = _label(g, n)
        bw = max(1.2, 0.13 * len(label) + 0.5)
        if d["kind"] == "state":
            ax.add_patch(Circle((x, y), 0.55, fc=fills.get(n, fill), ec=line, lw=1.4, zorder=3, alpha=STATE_ALPHA,
                                gid=n))     # the SVG id: state:NAME
            ax.add_patch(Circle((x, y), 0.55, fc="none", ec=line, lw=1.4, zorder=3))
            if n == initial:
                ax.add_patch(Circle((x, y), 0.66, fc="none", ec=line, lw=1.2, zorder=3))
                ax.add_patch(FancyArrowPatch((x - 1.25, y + 0.75), (x - 0.5, y + 0.42), arrowstyle="-|>",
                                             mutation_scale=10, color="#222222", lw=1.3, zorder=3))
                ax.plot([x - 1.25], [y + 0.75], "o", color="#222222", ms=4, zorder=3)
                ax.text(x - 1.3, y + 0.9, "initial", fontsize=7, ha="center", va="bottom", zorder=4)
            boxes[n] = ("circle", 0.66 if n == initial else 0.55)
        else:
            style = "round,pad=0.08,rounding_size=0.3" if d["kind"] == "hormone" else "round,pad=0.05,rounding_size=0.05"
            ax.add_patch(FancyBboxPatch((x - bw / 2, y - 0.28), bw, 0.56, boxstyle=style, fc=fill, ec=line,
                                        lw=1.6 if d["kind"] == "hormone" else 1.0, zorder=3))
            boxes[n] = ("box", bw)
        ax.text(x, y, label, ha="center", va="center", fontsize=9, zorder=4,
                fontweight="bold" if d["kind"] == "hormone" else "normal")

    def anchor(n, toward):
        x, y = pos[n]
        tx, ty = toward
        kind, size = boxes[n]
        dx, dy = tx - x, ty - y
        dist = math.hypot(dx, dy) or 1.0
        if kind == "circle":
            return (x + dx / dist * size, y + dy / dist * size)
        hw, hh = size / 2 + 0.08, 0.36
        s = min(hw / abs(dx) if dx else math.inf, hh / abs(dy) if dy else math.inf)
        return (x + dx * s, y + dy * s)

    labels = []                             # (text, the arc's a, control point, b) placed after the edges
    for u, v, d in g.edges(data=True):
        if u not in pos or v not in pos:
            continue
        role = d["role"]
        if role == "transition" and (u, v) in never and (u, v) not in guards:
            continue                        # only `when false` between them: never taken, not drawn
        colour, head = EDGE_STYLE.get(role, ("#616161", "normal"))
        ls = "-"
        if role in ("guard", "entry", "state", "condition", "range", "init"):
            colour, ls = "#b0b0b0", ":"
        elif d["timing"] == "prev":
            ls = "--"
        if role == "transition":
            colour = "#222222"
        style = "-[,widthB=0.35,lengthB=0.0" if head == "tee" else "-|>,head_width=0.18,head_length=0.3"
        if u == v:
            x, y = pos[u]
            ax.add_patch(FancyArrowPatch((x - 0.3, y + 0.3), (x + 0.3, y + 0.3), connectionstyle="arc3,rad=-1.6",
                                         arrowstyle=style, color=colour, ls=ls, lw=1.1, zorder=2))
            continue
        a, b = anchor(u, pos[v]), anchor(v, pos[u])
        rad = 0.25 if role == "transition" else (0.12 if g.has_edge(v, u) else 0.0)
        ax.add_patch(FancyArrowPatch(a, b, connectionstyle=f"arc3,rad={rad}", arrowstyle=style,
                                     mutation_scale=10, color=colour, ls=ls, lw=1.3 if role in EDGE_STYLE else 1.0,
                                     zorder=2))
        if role == "transition" and (u, v) in guards:
            # arc3 is a quadratic Bezier whose control point is offset from the middle by rad x length
            mx, my = (a[0] + b[0]) / 2, (a[1] + b[1]) / 2
            dx, dy = b[0] - a[0], b[1] - a[1]
            labels.append((guards[(u, v)], a, (mx + rad * dy, my - rad * dx), b))
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    present = {d["kind"] for _, d in g.nodes(data=True)}
    kinds = [("input", "host input"), ("param", "parameter"), ("hormone", "hormone"), ("let", "derived value"),
             ("memory", "memory"), ("emit", "message"), ("output", "output")]
    legend = [Patch(fc=KIND_STYLE[k][0], ec=KIND_STYLE[k][1], label=name) for k, name in kinds if k in present]
    legend += [Line2D([0], [0], color="#2e7d32", lw=1.5, label="stimulus"),
               Line2D([0], [0], color="#c62828", lw=1.5, label="inhibitor"),
               Line2D([0], [0], color="#616161", lw=1.2, ls="--", label="previous tick"),
               Line2D([0], [0], color="#b0b0b0", lw=1.2, ls=":", label="guard / condition"),
               Line2D([0], [0], color="#222222", lw=1.5, label="transition (n: the order tried)")]
    n_off = len(disabled_transitions(model))
    if n_off:
        legend.append(Line2D([0], [0], color="none", label=f"{n_off} transition{'s' * (n_off > 1)} 'when false' "
                                                             "(disabled by an override): not drawn"))
    ax.legend(handles=legend, loc="upper left", fontsize=8, frameon=False, ncol=min(6, len(legend)),
              bbox_to_anchor=(0, -0.01))
    ax.set_title(title or g.graph.get("name", ""), fontsize=12)
    ax.set_xlim(min(xs) - 1.8, max(xs) + 1.8 + (1.2 if guards else 0))
    ax.set_ylim(min(ys) - 1.3, max(ys) + 1.0 + (0.6 if guards else 0))
    fig.tight_layout()
    _place_labels(fig, ax, labels)
    fig.savefig(path, format=fmt, dpi=dpi if fmt == "png" else None, bbox_inches="tight",
                metadata={"Date": None} if fmt == "svg" else None)


#: the opacity of a state's fill in the graph (its colour from endocrine.style.state_colours)
STATE_ALPHA = 0.65


def _place_labels(fig, ax, labels) -> None:
    """Each guard label on its arc, at the first of several points along it (the middle first)
    where its box overlaps no node and no label placed before; where every point overlaps,
    the one that overlaps least."""
    renderer = fig.canvas.get_renderer()
    taken = [p.get_window_extent(renderer) for p in ax.patches if p.get_zorder() >= 3]
    taken = [b.expanded(1.0, 1.0) for b in taken]

    def overlap(b1, b2) -> float:
        w = min(b1.x1, b2.x1) - max(b1.x0, b2.x0)
        h = min(b1.y1, b2.y1) - max(b1.y0, b2.y0)
        return w * h if w > 0 and h > 0 else 0.0
    for text, a, c, b in labels:
        t = ax.text(0, 0, text, fontsize=6.5, ha="center", va="center", zorder=5, color="#222222",
                    bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "#cccccc", "lw": 0.5, "alpha": 0.9})
        best = None
        for f in (0.5, 0.4, 0.6, 0.3, 0.7, 0.22, 0.78, 0.15, 0.85):
            x = (1 - f) ** 2 * a[0] + 2 * (1 - f) * f * c[0] + f ** 2 * b[0]
            y = (1 - f) ** 2 * a[1] + 2 * (1 - f) * f * c[1] + f ** 2 * b[1]
            t.set_position((x, y))
            box = _label_box(t, renderer)
            cost = sum(overlap(box, o) for o in taken)
            if best is None or cost < best[0]:
                best = (cost, (x, y), box)
            if cost == 0:
                break
        t.set_position(best[1])
        taken.append(best[2])


def label_boxes(fig, ax=None) -> list:
    """The display boxes of a drawn graph's guard labels (the texts with a box at z-order 5),
    for tests and checks: [(text, Bbox)]."""
    renderer = fig.canvas.get_renderer()
    ax = ax or fig.axes[0]
    return [(t.get_text(), _label_box(t, renderer)) for t in ax.texts if t.get_zorder() == 5]


def _label_box(t, renderer):
    """A text's box with its rounded frame (the frame is sized when the text is drawn)."""
    t.draw(renderer)
    patch = t.get_bbox_patch()
    return patch.get_window_extent(renderer) if patch is not None else t.get_window_extent(renderer)


class ModelGraph:
    """A model's hormone network as a picture for notebooks and scripts (what ``endocrine
    graph`` draws): shown inline in Jupyter (``_repr_svg_``), ``save(path)`` as SVG or PNG,
    ``dot`` (Graphviz text), ``nodes`` and ``edges`` (plain data).

    >>> from endocrine import draw
    >>> g = draw("models/ch4/sleep.endo")
    >>> g
    <ModelGraph sleep_arbitration: 17 nodes, 31 edges; states search, approach, carry, retreat, rest>
    >>> g.svg.lstrip().startswith("<?xml") and "</svg>" in g.svg
    True
    """

    def __init__(self, graph: nx.DiGraph, name: str, title: str | None = None, params: bool = False,
                 model=None, sources: dict | None = None):
        self.graph, self.name, self.title, self.params = graph, name, title, params
        self.model, self.sources = model, sources       # for the guards and the initial state
        self._svg = None

    @property
    def nodes(self) -> list[dict]:
        return [{"id": n, **d} for n, d in _visible(self.graph, self.params).nodes(data=True)]

    @property
    def edges(self) -> list[dict]:
        return [{"source": u, "target": v, **d} for u, v, d in _visible(self.graph, self.params).edges(data=True)]

    @property
    def state_names(self) -> list[str]:
        return [d["name"] for d in self.nodes if d["kind"] == "state"]

    @property
    def dot(self) -> str:
        return to_dot(self.graph, self.params, self.model, self.sources)

    @property
    def svg(self) -> str:
        if self._svg is None:
            import io
            buf = io.BytesIO()
            draw(self.graph, buf, "svg", self.params, title=self.title, model=self.model, sources=self.sources)
            self._svg = buf.getvalue().decode("utf-8")
        return self._svg

    def _repr_svg_(self) -> str:
        return self.svg

    def save(self, path, fmt: str | None = None) -> Path:
        """Write the picture (``svg`` or ``png``, by default from the extension; ``dot``)
        atomically. Returns the path."""
        from endocrine.outputs import atomic_output
        fmt = (fmt or Path(path).suffix.lstrip(".")).lower()
        if fmt not in ("svg", "png", "dot"):
            raise ValueError(f"cannot draw to '{path}': give a .svg, .png or .dot file (or fmt=)")
        with atomic_output(path) as tmp:
            if fmt == "dot":
                tmp.write_text(self.dot, encoding="utf-8")
            else:
                draw(self.graph, tmp, fmt, self.params, title=self.title, model=self.model, sources=self.sources)
        return Path(path)

    def __repr__(self) -> str:
        n, e = len(self.nodes), len(self.edges)
        states = self.state_names
        return f"<ModelGraph {self.name}: {n} nodes, {e} edges" + (f"; states {', '.join(states)}>" if states else ">")
