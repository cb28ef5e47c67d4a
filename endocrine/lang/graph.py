"""Stage 5: the dependency graph of a model (a networkx DiGraph).

Nodes are ``"<kind>:<name>"`` (kinds: param, input, hormone, let, memory, emit, output,
state). An edge ``u -> v`` means *v reads u*. Edge attributes:

* ``timing``: ``"same"`` (v reads u's value of this tick) or ``"prev"`` (the previous tick's);
  a message field read by a receiver is always ``"prev"``.
* ``role``: stimulus, inhibitor, base, decay, expr, guard, clause, entry, output, emit,
  message, transition, state.
* ``sign``: +1 (more u, more v), -1 (more u, less v) or 0 (unknown or mixed).

The same-tick subgraph over derived values and hormones must be acyclic; its topological
order is the evaluation order every target uses (:func:`evaluation_order`).

>>> from endocrine.lang.frontend import check_text
>>> res = check_text('''model m host foraging
... input avoiding: bool
... hormone a in 0..10 { decay 0.9 stimulus 2 * avoiding }
... let twice = 2 * a
... output speed = twice''')
>>> g = build_graph(res.model)
>>> g.edges["hormone:a", "let:twice"]["timing"], g.edges["input:avoiding", "hormone:a"]["sign"]
('same', 1)
"""
from __future__ import annotations

import itertools

import networkx as nx

from endocrine.lang import ir
from endocrine.lang.builtins import BUILTINS

VALUE_KINDS = ("param", "input", "hormone", "let", "memory")


def node_id(kind: str, name: str) -> str:
    return f"{kind}:{name}"


def _mono(e, key: tuple[str, str]):
    """Sign of d(e)/d(key): +1, -1, 0 (unknown) or None (e does not depend on key)."""
    if isinstance(e, ir.Ref):
        own = (e.target, e.name) == key
        idx = _mono(e.index, key) if e.index is not None else None
        if own:
            return 1 if idx is None else 0
        return None if idx is None else 0
    if isinstance(e, ir.Field_):
        if key == ("emit", e.name):
            return 1
        return None if e.index is None or _mono(e.index, key) is None else 0
    if isinstance(e, (ir.Num, ir.BoolConst)):
        return None
    if isinstance(e, ir.Unary):
        s = _mono(e.operand, key)
        return None if s is None else -s
    if isinstance(e, ir.Binary):
        a, b = _mono(e.left, key), _mono(e.right, key)
        if e.op == "+" or e.op in ("and", "or"):
            return _combine(a, b)
        if e.op == "-":
            return _combine(a, None if b is None else -b)
        if e.op in (">", ">="):
            return _combine(a, None if b is None else -b)
        if e.op in ("<", "<="):
            return _combine(None if a is None else -a, b)
        if e.op == "*":
            return _combine(_scale(a, _const_sign(e.right)), _scale(b, _const_sign(e.left)))
        if e.op == "/":
            num = _scale(a, _const_sign(e.right))
            den = None if b is None else (0 if _const_sign(e.left) == 0 else -b * _const_sign(e.left))
            return _combine(num, den)
        return None if a is None and b is None else 0
    if isinstance(e, ir.IfElse):
        c, a, b = _mono(e.cond, key), _mono(e.then, key), _mono(e.other, key)
        if c is not None:
            return 0
        return _combine(a, b)
    if isinstance(e, ir.Call):
        signs = [_mono(x, key) for x in e.args]
        if all(s is None for s in signs):
            return None
        rule = BUILTINS[e.func].mono
        if rule in ("args", "first"):
            if rule == "first":
                signs = signs[:1] + [None if s is None else 0 for s in signs[1:]]
            out = None
            for s in signs:
                out = _combine(out, s)
            return out
        return 0
    if isinstance(e, ir.Reduce):
        parts = [_mono(x, key) for x in (e.body, e.default)]
        w = _mono(e.where, key) if e.where is not None else None
        if e.op == "count":
            return w      # more matching messages, more count
        if e.op == "any" and e.body is None:
            return w
        out = None
        for s in parts:
            out = _combine(out, s)
        if w is not None:
            return 0
        if e.op in ("argmax", "argmin") and out is not None:
            return 0
        return out
    return 0


def _combine(a, b):
    if a is None:
        return b
    if b is None:
        return a
    return a if a == b else 0


def _scale(s, k):
    if s is None:
        return None
    return s * k


def _const_sign(e) -> int:
    """Sign of an expression that does not vary much: literals and parameters (0 if unknown)."""
    if isinstance(e, ir.Num):
        return (e.value > 0) - (e.value < 0)
    if isinstance(e, ir.Ref) and e.target == "param":
        return 1  # parameters are weights; the analysis refines with their defaults
    if isinstance(e, ir.BoolConst):
        return 1
    if isinstance(e, ir.Ref) and e.target in ("input", "hormone"):
        return 1 if e.type == "bool" or e.target == "hormone" else 0
    if isinstance(e, ir.Binary) and e.op in ("*", "/"):
        return _const_sign(e.left) * _const_sign(e.right)
    if isinstance(e, ir.Unary) and e.op == "neg":
        return -_const_sign(e.operand)
    return 0


def _sources(e):
    """(kind, name, prev) of every definition an expression reads; message fields as emits."""
    out = set()
    for n in ir.walk(e):
        if isinstance(n, ir.Ref) and n.target in VALUE_KINDS:
            out.add((n.target, n.name, n.prev))
        elif isinstance(n, ir.Field_) and n.name not in ("distance", "bearing"):
            out.add(("emit", n.name, True))
        elif isinstance(n, ir.Call) and n.func == "in_state" and n.state:
            out.add(("state", n.state, True))
    return out


def build_graph(m: ir.Model) -> nx.DiGraph:
    g = nx.DiGraph(name=m.name)
    for kind, group in (("param", m.params), ("input", m.inputs), ("hormone", m.hormones), ("let", m.lets),
                        ("memory", m.memories), ("emit", m.emits), ("output", m.outputs), ("state", m.states)):
        for d in group:
            g.add_node(node_id(kind, d.name), kind=kind, name=d.name, span=d.span.model_dump(),
                       family=getattr(d, "family", None))

    def link(src_kind, src, dst, timing, role, sign):
        u = node_id(src_kind, src)
        if u not in g or dst not in g:
            return
        if g.has_edge(u, dst):
            old = g.edges[u, dst]
            old["sign"] = old["sign"] if old["sign"] == sign else 0
            if timing == "same":
                old["timing"] = "same"
            return
        g.add_edge(u, dst, timing=timing, role=role, sign=sign)

    def add_expr(e, dst, role, base_sign=1, kind_timing=None):
        for kind, name, prev in _sources(e):
            s = _mono(e, (kind, name))
            sign = 0 if s is None else s * base_sign
            timing = "prev" if prev or kind == "state" else "same"
            if kind in ("param", "input"):
                timing = "same"
            link(kind, name, dst, timing, role, sign)

    for h in m.hormones:
        dst = node_id("hormone", h.name)
        for t in h.terms:
            add_expr(t.expr, dst, "stimulus" if t.sign > 0 else "inhibitor", t.sign)
            if t.cond is not None:
                add_expr(t.cond, dst, "condition", 0)
        if h.base is not None:
            add_expr(h.base, dst, "base")
        add_expr(h.decay, dst, "decay", 0)
        for e in (h.lo, h.hi, h.init):
            if e is not None:
                add_expr(e, dst, "range", 0)
    for l in m.lets:
        add_expr(l.expr, node_id("let", l.name), "expr")
    for mem in m.memories:
        dst = node_id("memory", mem.name)
        add_expr(mem.init, dst, "init", 0)
        for c in mem.clauses:
            add_expr(c.expr, dst, "clause", 0)
            if c.cond is not None:
                add_expr(c.cond, dst, "condition", 0)
            if c.trigger == "enter" and c.state:
                link("state", c.state, dst, "same", "entry", 0)
    for em in m.emits:
        add_expr(em.expr, node_id("emit", em.name), "emit")
    for o in m.outputs:
        add_expr(o.expr, node_id("output", o.name), "output")
    for t in m.transitions:
        dst = node_id("state", t.dst)
        link("state", t.src, dst, "same", "transition", 0)
        add_expr(t.guard, dst, "guard", 0)
    return g


def same_tick_graph(g: nx.DiGraph) -> nx.DiGraph:
    """Derived values and hormones, with only the same-tick edges between them."""
    nodes = [n for n, d in g.nodes(data=True) if d["kind"] in ("let", "hormone")]
    sub = nx.DiGraph()
    sub.add_nodes_from(nodes)
    sub.add_edges_from((u, v) for u, v, d in g.edges(data=True)
                       if d["timing"] == "same" and u in sub and v in sub)
    return sub


def same_tick_cycle(g: nx.DiGraph) -> list[str] | None:
    """A same-tick cycle as a list of node ids (first == last), or None."""
    sub = same_tick_graph(g)
    if nx.is_directed_acyclic_graph(sub):      # linear; find_cycle alone is quadratic on a long chain
        return None
    # search only from the nodes that can reach a cycle (the same first cycle find_cycle reports)
    cond = nx.condensation(sub)
    members = cond.graph["mapping"]
    cyclic = {c for c in cond if len(cond.nodes[c]["members"]) > 1 or
              any(sub.has_edge(n, n) for n in cond.nodes[c]["members"])}
    reaches = set(cyclic)
    for c in reversed(list(nx.topological_sort(cond))):
        if any(s in reaches for s in cond.successors(c)):
            reaches.add(c)
    keep = [n for n in sub if members[n] in reaches]
    try:
        edges = nx.find_cycle(sub.subgraph(keep))
    except nx.NetworkXNoCycle:
        return None
    return [u for u, _ in edges] + [edges[0][0]]


def evaluation_order(g: nx.DiGraph) -> list[str]:
    """Hormones and derived values in the order one tick computes them (ties broken by name
    order of declaration, so the order is deterministic)."""
    sub = same_tick_graph(g)
    rank = {n: i for i, n in enumerate(g.nodes)}
    return list(nx.lexicographical_topological_sort(sub, key=lambda n: rank[n]))


def feedback_loops(g: nx.DiGraph, limit: int = 200) -> list[dict]:
    """Every feedback loop through hormones, derived values, memories and message fields,
    with its sign (+1 reinforcing, -1 balancing, 0 unknown) and whether it runs through
    other robots (messages)."""
    keep = [n for n, d in g.nodes(data=True) if d["kind"] in ("hormone", "let", "memory", "emit")]
    sub = g.subgraph(keep)
    loops = []
    for cyc in itertools.islice(nx.simple_cycles(sub, length_bound=8), limit):
        signs = [sub.edges[u, v]["sign"] for u, v in zip(cyc, cyc[1:] + cyc[:1])]
        sign = 0 if 0 in signs else (1 if signs.count(-1) % 2 == 0 else -1)
        loops.append({"nodes": cyc, "sign": sign,
                      "via_messages": any(sub.nodes[n]["kind"] == "emit" for n in cyc)})
    loops.sort(key=lambda l: (len(l["nodes"]), l["nodes"]))
    return loops


def to_json(g: nx.DiGraph) -> dict:
    return nx.node_link_data(g, edges="edges")
