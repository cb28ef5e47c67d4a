"""``endocrine check --explain``: the static analysis as a table (and as JSON)."""
from __future__ import annotations

import math

from endocrine.lang.graph import feedback_loops


def _f(x, digits=4) -> str:
    if x is None:
        return "-"
    if isinstance(x, float) and math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return f"{x:.{digits}g}"


def _short(node: str) -> str:
    kind, name = node.split(":", 1)
    return f"msg.{name}" if kind == "emit" else name


def explain_json(res) -> dict:
    a = res.analysis
    rows = []
    for name, r in a.hormones.items():
        rows.append({"hormone": name, "range": [r.lo, r.hi], "decay": r.decay, "base": r.base,
                     "settling_point": r.settling, "relevance_window_ticks": r.window,
                     "reachable": [r.reach_lo, r.reach_hi], "saturates": r.saturates,
                     "max_stimulus_per_tick": r.stimulus_hi})
    loops = [{"loop": [_short(n) for n in l["nodes"]], "sign": l["sign"],
              "via_messages": l["via_messages"]} for l in feedback_loops(res.graph)]
    return {"hormones": rows, "feedback_loops": loops,
            "thresholds": [{"span": str(d.span), "message": d.message} for d in res.diagnostics if d.code == "W604"]}


def explain_table(res) -> str:
    a = res.analysis
    head = ["hormone", "range", "decay", "base", "settles at", "window (ticks)", "reaches", "saturates",
            "max stim/tick"]
    rows = []
    for name, r in a.hormones.items():
        rows.append([name, f"{_f(r.lo)}..{_f(r.hi)}", _f(r.decay, 6), _f(r.base), _f(r.settling),
                     _f(r.window, 5), f"{_f(r.reach_lo)}..{_f(r.reach_hi)}", "yes" if r.saturates else "no",
                     _f(r.stimulus_hi)])
    widths = [max(len(h), *(len(row[i]) for row in rows)) if rows else len(h) for i, h in enumerate(head)]
    fmt = lambda cells: "  ".join(c.ljust(w) for c, w in zip(cells, widths)).rstrip()
    out = [f"{res.path}: {res.model.name}", fmt(head), fmt(["-" * w for w in widths])]
    out += [fmt(r) for r in rows]
    loops = feedback_loops(res.graph)
    out.append("")
    if loops:
        out.append("feedback loops (sign: + reinforcing, - balancing, ? unknown):")
        for l in loops:
            s = {1: "+", -1: "-", 0: "?"}[l["sign"]]
            names = [_short(n) for n in l["nodes"]]
            via = "  (through other robots' messages)" if l["via_messages"] else ""
            out.append(f"  {s}  {' -> '.join(names + names[:1])}{via}")
    else:
        out.append("feedback loops: none")
    warn = [d for d in res.diagnostics if d.code == "W604"]
    if warn:
        out.append("thresholds never reached:")
        out += [f"  {d.span}: {d.message}" for d in warn]
    return "\n".join(out) + "\n"
