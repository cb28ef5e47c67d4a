"""Stage 6: checks on the IR. One function per rule; each returns diagnostics and never
raises (the runner turns an unexpected exception into E999 rather than a traceback).

Each rule's docstring shows a model fragment it rejects; each rule has a fixture in
``tests/fixtures/check/invalid/`` naming the exact diagnostic it must produce.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import networkx as nx

from endocrine.lang import ir
from endocrine.lang.analysis import Analysis, const_value
from endocrine.lang.diagnostics import Diagnostic, Span, did_you_mean
from endocrine.lang.graph import node_id, same_tick_cycle
from endocrine.lang.profiles import Profile, available_profiles


@dataclass
class CheckContext:
    model: ir.Model
    graph: nx.DiGraph
    profile: Profile | None
    profile_error: str | None
    analysis: Analysis
    # where each state's behaviour is written (the IR keeps only the state's own span)
    behaviour_spans: dict[str, Span] = field(default_factory=dict)


Rule = Callable[[CheckContext], list[Diagnostic]]
RULES: list[Rule] = []


def rule(fn: Rule) -> Rule:
    RULES.append(fn)
    return fn


def D(code, msg, span, **kw) -> Diagnostic:
    return Diagnostic.make(code, msg, span, **kw)


# ---- host profile ------------------------------------------------------------------------
@rule
def host_profile_known(c: CheckContext) -> list[Diagnostic]:
    """The model names a host profile that exists.

        model m host forage      # E401: unknown host profile 'forage' (did you mean 'foraging'?)
    """
    m = c.model
    if m.host is None:
        return [D("E408", "the model names no host profile", m.span,
                  hint=f"add 'host PROFILE' after the model name; profiles: {', '.join(available_profiles())}")]
    if c.profile is None:
        return [D("E401", f"unknown host profile '{m.host}'", m.host_span or m.span,
                  hint=did_you_mean(m.host, available_profiles()) or
                  f"profiles are: {', '.join(available_profiles())}")]
    return []


@rule
def inputs_provided(c: CheckContext) -> list[Diagnostic]:
    """Every input is one the host provides, with the host's type, within the host's range.

        input hungry: bool       # E402: the host 'foraging' provides no input 'hungry'
    """
    p = c.profile
    if p is None:
        return []
    out = []
    for i in c.model.inputs:
        spec = p.inputs.get(i.name)
        if spec is None:
            out.append(D("E402", f"the host '{p.name}' provides no input '{i.name}'", i.span,
                         hint=did_you_mean(i.name, p.inputs) or f"its inputs are: {', '.join(sorted(p.inputs))}"))
            continue
        want = {"bool": "bool", "int": "float", "float": "float"}.get(spec.type, f"index:{spec.type}")
        if i.type != "error" and i.type != want:
            out.append(D("E403", f"input '{i.name}' is {_tw(spec.type)} on host '{p.name}', "
                         f"not {_tw(i.type)}", i.span, hint=f"declare it as: input {i.name}: {spec.type}"))
            continue
        if spec.range and (i.lo is not None and i.lo < spec.range[0] or i.hi is not None and i.hi > spec.range[1]):
            out.append(D("E407", f"range of input '{i.name}' goes outside the host's "
                         f"{spec.range[0]:g}..{spec.range[1]:g}", i.span,
                         hint="narrow the range, or leave it out to use the host's"))
    return out


@rule
def outputs_accepted(c: CheckContext) -> list[Diagnostic]:
    """Every output is one the host can take, of the host's type.

        output wheel = 1         # E404: the host 'mapping' takes no output 'wheel'
    """
    p = c.profile
    if p is None:
        return []
    out = []
    for o in c.model.outputs:
        spec = p.outputs.get(o.name)
        if spec is None:
            out.append(D("E404", f"the host '{p.name}' takes no output '{o.name}'", o.span,
                         hint=did_you_mean(o.name, p.outputs) or
                         (f"its outputs are: {', '.join(sorted(p.outputs))}" if p.outputs else "it takes no outputs")))
            continue
        want = "float" if spec.type in ("int", "float") else ("bool" if spec.type == "bool" else f"index:{spec.type}")
        got = o.type
        if got == "error":
            continue
        if want.startswith("index:") or got.startswith("index:"):
            ok = want == got
        else:
            ok = want == "float" or got == "bool"
        if not ok:
            out.append(D("E404", f"output '{o.name}' must be {_tw(spec.type)} for host '{p.name}', "
                         f"but this is {_tw(got)}", o.span))
    return out


def _constant_leaves(e, params):
    """(value, expr) of every constant an output can be assigned: the expression itself, or the
    branches of an ``if`` (a branch that is not constant has no leaf)."""
    v = const_value(e, params)
    if v is not None:
        return [(v, e)]
    if isinstance(e, ir.IfElse):
        return _constant_leaves(e.then, params) + _constant_leaves(e.other, params)
    return []


@rule
def outputs_in_range(c: CheckContext) -> list[Diagnostic]:
    """An output assigned a constant outside the range the host declares for it (in its unit).

        output speed = 1000      # W608: 1000 cm/s is outside the host's range for 'speed', 0..60 cm/s
    """
    p = c.profile
    if p is None:
        return []
    out = []
    for o in c.model.outputs:
        spec = p.outputs.get(o.name)
        if spec is None or spec.range is None or o.type == "error":
            continue
        lo, hi = spec.range
        unit = f" {spec.unit}" if spec.unit else ""
        for v, e in _constant_leaves(o.expr, c.analysis.params):
            if not (lo <= v <= hi) and not math.isnan(v):
                out.append(D("W608", f"output '{o.name}' is {v:g}{unit}, outside the host's range "
                             f"{lo:g}..{hi:g}{unit}", e.span or o.span,
                             hint=f"host '{p.name}' takes '{o.name}' in {lo:g}..{hi:g}{unit}"
                                  + (f" ({spec.doc})" if spec.doc else "")))
    return out


@rule
def behaviours_provided(c: CheckContext) -> list[Diagnostic]:
    """Every state runs a behaviour the host has.

        states { search: wander }   # E405: the host 'foraging' has no behaviour 'wander'
    """
    p = c.profile
    if p is None:
        return []
    return [D("E405", f"the host '{p.name}' has no behaviour '{s.behaviour}'",
              c.behaviour_spans.get(s.name, s.span),
              hint=did_you_mean(s.behaviour, p.behaviours) or f"its behaviours are: {', '.join(sorted(p.behaviours))}")
            for s in c.model.states if s.behaviour not in p.behaviours]


@rule
def families_provided(c: CheckContext) -> list[Diagnostic]:
    """A family taken from the host is one the host defines.

        family zone from host    # E406: the host 'foraging_areas' defines no family 'zone'
    """
    p = c.profile
    if p is None:
        return []
    out = []
    for f in c.model.families:
        if f.members is None and f.name not in p.families:
            out.append(D("E406", f"the host '{p.name}' defines no family '{f.name}'", f.span,
                         hint=did_you_mean(f.name, p.families) or
                         (f"its families are: {', '.join(p.families)}" if p.families else
                          "list the members instead: family NAME = { a, b }")))
    return out


@rule
def messages_supported(c: CheckContext) -> list[Diagnostic]:
    """A model that emits or reads messages runs on a host that delivers them.

        model m host foraging
        emit total = 1           # E508: the host 'foraging' delivers no messages
    """
    p = c.profile
    if p is None or p.messages is not None:
        return []
    out = [D("E508", f"the host '{p.name}' delivers no messages between robots", e.span,
             hint="choose a host with messages, e.g. foraging_areas or mapping") for e in c.model.emits]
    for owner, role, e in ir.model_exprs(c.model):
        for n in ir.walk(e):
            if isinstance(n, ir.Reduce) and n.source == "received":
                out.append(D("E508", f"the host '{p.name}' delivers no messages between robots", n.span,
                             hint="choose a host with messages, e.g. foraging_areas or mapping"))
    return out


# ---- meaning -----------------------------------------------------------------------------
@rule
def same_tick_cycles(c: CheckContext) -> list[Diagnostic]:
    """Values computed in one tick may not depend on themselves within that tick.

        let a = b + 1
        let b = a * 2            # E501: same-tick cycle: a -> b -> a
    """
    cyc = same_tick_cycle(c.graph)
    if not cyc:
        return []
    names = [n.split(":", 1)[1] for n in cyc]
    first = c.graph.nodes[cyc[0]]
    span = Span(**first["span"])
    hormones = [n.split(":", 1)[1] for n in cyc if n.startswith("hormone:")]
    hint = (f"read the previous tick's value with prev({hormones[0]})" if hormones else
            "one of these values must use prev(...) to read the previous tick")
    return [D("E501", "same-tick cycle: " + " -> ".join(names), span,
              notes=[f"'{b}' reads '{a}' in the same tick" for a, b in zip(names, names[1:])], hint=hint)]


@rule
def decay_in_range(c: CheckContext) -> list[Diagnostic]:
    """A hormone's decay is in (0, 1].

        hormone h in 0..1 { decay 1.2 }   # E502: decay of 'h' is 1.2, outside (0, 1]
    """
    out = []
    for h in c.model.hormones:
        v = const_value(h.decay, c.analysis.params)
        if v is None:
            lo, hi = c.analysis.intervals(h.decay)
            if lo > 0 and hi <= 1:
                continue
            if math.isinf(lo) or math.isinf(hi):
                continue
            out.append(D("E502", f"decay of '{h.name}' can be {lo:g}..{hi:g}, outside (0, 1]", h.decay.span,
                         hint="clamp it, e.g. clamp(x, 0.001, 1)"))
        elif not (0 < v <= 1):
            out.append(D("E502", f"decay of '{h.name}' is {v:g}, outside (0, 1]", h.decay.span,
                         hint="a decay of 0.999 keeps ~0.1% per tick; relevance(N, sat=S) derives one from a window"))
    return out


@rule
def division_by_zero(c: CheckContext) -> list[Diagnostic]:
    """A divisor whose range, from the declared ranges, contains zero.

        input d: float in 0..500
        let inv = 1 / d          # E503: the divisor can be 0 (its range is 0..500)
    """
    out = []
    iv = c.analysis.intervals
    for owner, role, e in ir.model_exprs(c.model):
        for n in ir.walk(e):
            if isinstance(n, ir.Binary) and n.op == "/" and n.type != "error":
                lo, hi = iv(n.right)
                if lo <= 0 <= hi and not (math.isinf(lo) and math.isinf(hi)):
                    out.append(D("E503", f"the divisor can be 0 (its range is {lo:g}..{hi:g})", n.right.span,
                                 hint="keep it away from zero, e.g. max(x, 1)"))
    return out


def _rng(iv) -> str:
    return f"{iv[0]:g}..{iv[1]:g}"


@rule
def function_domains(c: CheckContext) -> list[Diagnostic]:
    """An argument of ``sqrt``, ``log``, ``**`` or a helper whose range, from the declared ranges,
    leaves the function's domain: an error when it always does (E511, or E503 for a divisor
    that is always 0), a warning when it may (W607). A divisor inside a helper that can be 0
    is E503, like ``/``.

        let r = sqrt(0 - 1 - avoiding)         # E511: always negative (-2..-1)
        decay weight_for(250, 1, 0)            # E503: max_stimulus is 0 (0 / 0)
    """
    out = []
    iv = c.analysis.intervals
    pv = c.analysis.params

    def known(r):  # something is known about the range (as in E503)
        return not (math.isinf(r[0]) and math.isinf(r[1]))

    def divisor(arg, what: str, n):
        r = iv(arg)
        if r[0] <= 0 <= r[1] and known(r):
            word = "is 0" if r == (0.0, 0.0) else f"can be 0 (its range is {_rng(r)})"
            out.append(D("E503", f"{what} {word}: it divides", arg.span,
                         hint="keep it away from zero, e.g. max(x, 0.001)"))
            return True
        return False

    for owner, role, e in ir.model_exprs(c.model):
        for n in ir.walk(e):
            if n.type == "error":
                continue
            if isinstance(n, ir.Call) and n.func in ("sqrt", "log") and n.args:
                r = iv(n.args[0])
                if not known(r):
                    continue
                if n.func == "sqrt":
                    always, may, dom = r[1] < 0, r[0] < 0, "negative"
                else:
                    always, may, dom = r[1] <= 0, r[0] <= 0, "zero or negative"
                if always:
                    out.append(D("E511", f"the argument of {n.func} is always {dom} (its range is {_rng(r)}); "
                                 "the result is not a number", n.args[0].span,
                                 hint=f"{n.func} needs a {'positive' if n.func == 'log' else 'non-negative'} "
                                 "argument"))
                elif may:
                    out.append(D("W607", f"the argument of {n.func} can be {dom} (its range is {_rng(r)}); "
                                 "the result is then not a number", n.args[0].span,
                                 hint=f"keep it in the domain, e.g. {n.func}(max(x, "
                                 f"{'0.001' if n.func == 'log' else '0'}))"))
            elif isinstance(n, ir.Binary) and n.op == "**":
                a, b = iv(n.left), iv(n.right)
                bc = const_value(n.right, pv)
                whole = bc is not None and float(bc).is_integer()
                if not whole and known(a) and a[0] < 0:
                    if a[1] < 0 and bc is not None:
                        out.append(D("E511", f"a negative number ({_rng(a)}) to the power {bc:g} is not a number",
                                     n.left.span, hint="raise only non-negative numbers to fractional powers"))
                    else:
                        out.append(D("W607", f"the base of '**' can be negative (its range is {_rng(a)}) with "
                                     "a fractional power; the result is then not a number", n.left.span,
                                     hint="keep the base non-negative, e.g. max(x, 0) ** y"))
                elif known(a) and a[0] <= 0 <= a[1] and b[0] < 0:
                    always = a == (0.0, 0.0) and b[1] < 0
                    out.append(D("E511" if always else "W607",
                                 f"the base of '**' {'is' if always else 'can be'} 0 with a negative power "
                                 f"({_rng(b)}); the result is then infinite", n.left.span,
                                 hint="keep the base away from zero"))
            elif isinstance(n, ir.Call) and n.func == "weight_for" and len(n.args) == 3:
                divisor(n.args[2], "max_stimulus of weight_for", n)
            elif isinstance(n, ir.Call) and n.func == "relevance" and len(n.args) == 3:
                nn, sat, fin = n.args
                bad = divisor(nn, "the window n of relevance", n)
                bad |= divisor(sat, "sat of relevance", n)
                if not bad:
                    q = iv(ir.Binary(span=n.span, op="/", left=fin, right=sat, type="float"))
                    if known(q) and q[1] <= 0:
                        out.append(D("E511", f"fin / sat of relevance is never positive ({_rng(q)}); "
                                     "the decay is not a number", n.span, hint="sat and fin are both positive"))
                    elif known(q) and q[0] <= 0:
                        out.append(D("W607", f"fin / sat of relevance can be zero or negative ({_rng(q)}); "
                                     "the decay is then not a number", n.span,
                                     hint="sat and fin are both positive"))
    return out


@rule
def hormone_ranges(c: CheckContext) -> list[Diagnostic]:
    """A hormone's range is not empty and its initial value lies inside it.

        hormone h in 5..1 { decay 0.9 }   # E505: range 5..1 of 'h' is empty
    """
    out = []
    pv = c.analysis.params
    for h in c.model.hormones:
        lo, hi = const_value(h.lo, pv), const_value(h.hi, pv)
        if lo is not None and hi is not None and lo >= hi:
            out.append(D("E505", f"range {lo:g}..{hi:g} of '{h.name}' is empty", h.lo.span,
                         hint="write LOW..HIGH with LOW < HIGH"))
            continue
        if h.init is not None and lo is not None and hi is not None:
            v = const_value(h.init, pv)
            if v is not None and not lo <= v <= hi:
                out.append(D("E505", f"initial value {v:g} of '{h.name}' is outside its range {lo:g}..{hi:g}",
                             h.init.span))
    return out


@rule
def param_ranges(c: CheckContext) -> list[Diagnostic]:
    """A parameter's default lies within its declared range.

        param g = 2 in 0..1      # E509: default 2 of 'g' is outside 0..1
    """
    out = []
    pv = c.analysis.params
    for p in c.model.params:
        v = pv.get(p.name)
        lo = const_value(p.lo, pv) if p.lo is not None else None
        hi = const_value(p.hi, pv) if p.hi is not None else None
        if v is None:
            continue
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            out.append(D("E509", f"default {v:g} of '{p.name}' is outside {lo:g}..{hi:g}", p.default.span))
    return out


@rule
def param_defaults_finite(c: CheckContext) -> list[Diagnostic]:
    """A parameter's default is a finite number (every later stage needs its value).

        param big = 2 ** 2 ** 2 ** 2 ** 2 ** 5   # E512: overflows
        param z = 1 / 0                           # E512 (and E503)
    """
    out = []
    pv = c.analysis.params
    for p in c.model.params:
        if p.default.type == "error":
            continue
        v = pv.get(p.name)
        if v is not None and math.isfinite(v):
            continue
        refs = [x.name for x in ir.walk(p.default) if isinstance(x, ir.Ref) and x.target == "param"]
        if any(pv.get(r) is None or not math.isfinite(pv[r]) for r in refs):
            continue    # a parameter it reads has no value: reported there (or E510, a cycle)
        what = "is not a number" if v is not None and math.isnan(v) else \
            "is infinite" if v is not None else "has no value (it overflows, divides by zero or leaves a " \
            "function's domain)"
        out.append(D("E512", f"the default of parameter '{p.name}' {what}", p.default.span,
                     hint="give it a finite number"))
    return out


@rule
def index_memory_starts(c: CheckContext) -> list[Diagnostic]:
    """A memory holding a member of a family starts at a member that exists.

        family area = { a, b }
        memory target: area = 5      # E203: family 'area' has 2 members
    """
    out = []
    for mem in c.model.memories:
        if not mem.type.startswith("index:"):
            continue
        fam = mem.type[6:]
        v = const_value(mem.init, c.analysis.params)
        if v is None:
            continue
        size = c.analysis.intervals.family_size(fam)
        if not (math.isfinite(v) and 0 <= v < size and float(v).is_integer()):
            n = f"{size:g} members" if math.isfinite(size) else "members 0, 1, ..."
            out.append(D("E203", f"memory '{mem.name}' starts at member {v:g} of family '{fam}', which has {n}",
                         mem.init.span, hint="start at 0, the first member, or name a member"))
    return out


# ---- warnings ----------------------------------------------------------------------------
@rule
def unreachable_states(c: CheckContext) -> list[Diagnostic]:
    """A state no transition path from the initial state reaches (warning).

        initial search
        states { search: random_walk, rest: idle }   # W601: state 'rest' is unreachable
    """
    m = c.model
    if not m.initial or not m.states:
        return []
    g = nx.DiGraph()
    g.add_nodes_from(s.name for s in m.states)
    g.add_edges_from((t.src, t.dst) for t in m.transitions)
    if m.initial not in g:
        return []
    seen = nx.descendants(g, m.initial) | {m.initial}
    return [D("W601", f"state '{s.name}' cannot be reached from the initial state '{m.initial}'", s.span,
              hint=f"add a transition into it, e.g. {m.initial} -> {s.name} when ...")
            for s in m.states if s.name not in seen]


@rule
def states_without_exit(c: CheckContext) -> list[Diagnostic]:
    """A state with no transition out of it, in a machine of several states (warning).

        search -> rest when tired          # W602: state 'rest' has no way out
    """
    m = c.model
    if len(m.states) < 2:
        return []
    srcs = {t.src for t in m.transitions}
    return [D("W602", f"state '{s.name}' has no way out", s.span,
              hint=f"add a transition from it, e.g. {s.name} -> ... when ...")
            for s in m.states if s.name not in srcs]


@rule
def unread_hormones(c: CheckContext) -> list[Diagnostic]:
    """A hormone that nothing reads: no other value, guard, output or message (warning); only
    hormones declared in the file being checked.

        hormone lonely in 0..1 { decay 0.9 }   # W603: nothing reads hormone 'lonely'
    """
    g = c.graph
    out = []
    root = c.model.files[0] if c.model.files else None
    for h in c.model.hormones:
        if root is not None and h.span.file != root:
            continue      # a module's hormone may go unread in a combination
        nid = node_id("hormone", h.name)
        readers = [v for v in g.successors(nid) if v != nid] if nid in g else []
        if not readers:
            out.append(D("W603", f"nothing reads hormone '{h.name}'", h.span,
                         hint="use it in a guard, a stimulus, an output or an emit, or remove it"))
    return out


@rule
def thresholds_never_reached(c: CheckContext) -> list[Diagnostic]:
    """A comparison with a hormone that, given the input ranges, can never be true (warning).

        hormone h in 0..250 { decay 0.9 stimulus 1 * flag }   # reaches at most 10
        search -> rest when h > 50                             # W604
    """
    iv = c.analysis.intervals
    out = []
    from endocrine.lang.analysis import comparisons
    for owner, role, n in comparisons(c.model):
        if not any(isinstance(x, ir.Ref) and x.target == "hormone" for x in (n.left, n.right)):
            continue
        a, b = iv(n.left), iv(n.right)
        never = {">": a[1] <= b[0], ">=": a[1] < b[0], "<": a[0] >= b[1], "<=": a[0] > b[1]}[n.op]
        if never:
            h = n.left if isinstance(n.left, ir.Ref) and n.left.target == "hormone" else n.right
            r = c.analysis.hormones.get(h.name)
            reach = f"'{h.name}' stays within {r.reach_lo:.4g}..{r.reach_hi:.4g}" if r else ""
            out.append(D("W604", f"this comparison can never be true: {reach}", n.span,
                         notes=["from the declared input ranges and the hormone's decay and stimuli"],
                         hint="check the threshold, the weights or the decay"))
    return out


@rule
def unused_params(c: CheckContext) -> list[Diagnostic]:
    """A parameter that nothing uses (warning), declared in the file being checked (a module's
    parameter may go unused in a combination that overrides what used it).

        param spare = 3          # W605: parameter 'spare' is never used
    """
    g = c.graph
    out = []
    root = c.model.files[0] if c.model.files else None
    used_by_params = {x.name for q in c.model.params for e in (q.default, q.lo, q.hi) if e is not None
                      for x in ir.walk(e) if isinstance(x, ir.Ref) and x.target == "param"}
    for p in c.model.params:
        if root is not None and p.span.file != root:
            continue
        nid = node_id("param", p.name)
        if nid in g and g.out_degree(nid) == 0 and p.name not in used_by_params:
            out.append(D("W605", f"parameter '{p.name}' is never used", p.span, hint="remove it"))
    return out


def _tw(t: str) -> str:
    if t.startswith("index:"):
        return f"a member of '{t[6:]}'"
    return {"bool": "bool", "int": "a number", "float": "a number"}.get(t, f"a member of '{t}'")


def run_checks(ctx: CheckContext) -> list[Diagnostic]:
    out: list[Diagnostic] = []
    for r in RULES:
        try:
            out.extend(r(ctx))
        except Exception as e:  # a bug in a rule must not become a traceback for the user
            out.append(D("E999", f"internal error in check '{r.__name__}': {type(e).__name__}: {e}",
                         ctx.model.span, hint="please report this with the model file"))
    return out
