"""The C target: one dependency-free C99 header per model, printed from the shared lowering.

The header declares, all prefixed by the model's name so that several models link into one
program (names are mangled as :mod:`.names` says):

* ``<m>_params`` (parameters and their parameter-only constants), ``<m>_default_params``,
  ``<m>_update_params`` (recompute the constants after changing a parameter; returns 0, or the
  error code of a division by zero);
* ``<m>_state`` (one robot: hormones, memories, the state machine's state, its random seed),
  ``<m>_init``, and ``<m>_robot_seed(seed, i)``: robot i's seed, as Python's ``init(seed=...)``
  gives it (``<m>_replicate_robot_seed(seed, k, i)`` for replicate k);
* ``<m>_inputs``, ``<m>_outputs``, and ``<m>_check_inputs``: 0 when the inputs are admissible
  (bool 0 or 1, no NaN or infinity, family members in range, declared ranges), else the
  1-based number of the first bad field;
* ``<m>_message`` (the fields a robot emits each tick) and ``<m>_received`` (one received
  message: its fields, distance in cm, bearing in radians, positive to the left);
* ``int <m>_step(state, params, inputs, received, n_received, tick, outputs, emit)``: one tick;
  returns 0, or an error code whose .endo location ``<m>_error_where(code)`` gives
  (``"models/x.endo:3:17"``, a division by zero).

Without ``<m>_check_inputs`` a step takes any bool other than 0 as true, carries a NaN
through, and reads out of bounds for a family member out of range (undefined behaviour).
No dynamic allocation; families whose size the host decides have a compile-time size,
``<M>_<FAMILY>_SIZE`` (default 3, override with -D). Every block cites its .endo line.
The meaning is the reference interpreter's; ``endocrine verify --target c`` checks it.
"""
from __future__ import annotations

import copy

from endocrine._version import __version__

from endocrine.lang import ir
from endocrine.lang.builtins import GOLDEN, SEEDSEQ
from endocrine.backend.lowering import (Decl, DivGuard, Env, Lowering, Program, Set, Sym, lower, params_program, reads, to_float,
                       walk, where)
from endocrine.backend.names import c_comment, c_macro_part, c_string, cname, py
from endocrine.backend.printer import Printer, indent, unwrap

CODEGEN_VERSION = "2"
DEFAULT_FAMILY_SIZE = 3
CTYPE = {"float": "double", "bool": "int", "int": "int", "u64": "uint64_t"}


def c_type(t: str) -> str:
    """The C type of a stored value of IR type t."""
    return "int32_t" if t.startswith("index:") else "double"


class CPrinter(Printer):
    target = "c"
    TRUE, FALSE, AND, OR, INF, NAN = "1", "0", "&&", "||", "HUGE_VAL", "NAN"

    def __init__(self, prog: Program, lowering: Lowering | None = None):
        super().__init__(prog)
        self._lowering = lowering       # a fresh Lowering of this model, for constants (see _constants)
        self.p = cname(self.m.name)
        self.P = self.p.upper()
        self.code_base = 0          # error codes: step's division sites first, then update_params'

    def _constants(self) -> Lowering:
        """A Lowering with no hoisted constants (parameters stay symbols), built once: building
        one walks the whole model (layout, constants, the dependency graph)."""
        if self._lowering is None:
            self._lowering = Lowering(self.m)
        lw = self._lowering
        lw.consts, lw.sites, lw.values = {}, [], []
        return lw

    def K(self, fam: str) -> str:
        return f"{self.P}_{c_macro_part(fam)}_SIZE"

    family_size = K

    # -- syntax --
    CT = {"float": "double", "u64": "uint64_t", "i64": "int64_t", "int": "int"}

    def helper_name(self, name):
        return f"{self.p}_{name}"

    def libm(self, name):
        return name                     # <math.h>

    def function(self, name, params, ret, lines, value):
        head = f"static inline {self.CT[ret]} {name}({', '.join(f'{self.CT[t]} {n}' for t, n in params)})"
        if not lines or all(line.startswith("/*") for line in lines):
            return [f"{head} {{ return {value}; }}" + (f"  {lines[0]}" if lines else "")]
        return [head + " {"] + indent(lines + [f"return {value};"]) + ["}"]

    def u64(self, v):
        return f"UINT64_C(0x{v:X})"

    def shift(self, v):
        return str(v)

    def to_u64(self, x):
        return f"(uint64_t){x}"

    def seed_to_u64(self, x):
        return x                        # the state's seed is a uint64_t

    def u64_to_float(self, x):
        return f"(double)({x})"

    def not_(self, x):
        return f"(!{x})"

    def e_cond(self, e):
        return f"({self.expr(e.c)} ? {self.expr(e.a)} : {self.expr(e.b)})"

    def power(self, a, b):
        return f"pow({a}, {b})"

    def bool_to_float(self, x):
        return f"(double)({x})"

    int_to_float = bool_to_float

    def to_int(self, x):
        return f"(int)({x})"

    def comment(self, text):
        return f"/* {c_comment(text)} */"

    def statement(self, text):
        return text + ";"

    def declare(self, target, type):
        return f"{CTYPE[type]} {target}"

    def block(self, head, body):
        return [head + " {"] + indent(body) + ["}"]

    def else_block(self, if_lines, body):
        return if_lines[:-1] + ["} else {"] + indent(body) + ["}"]

    def if_head(self, cond):
        return f"if ({unwrap(cond)})"

    def loop_head(self, var, count):
        return f"for (int {var} = 0; {var} < {count}; ++{var})"

    def msgloop_head(self, j, body):
        v = self.expr(j)
        return f"for (size_t {v} = 0; {v} < n_received; ++{v})", []

    # -- names --
    SYMS = {**Printer.SYMS, "tmp": "{name}", "param": "p->{cname}", "const": "p->c{name}", "input": "in->{cname}",
            "field": "msgs[{msg}].fields.{cname}{index}", "distance": "msgs[{msg}].distance",
            "bearing": "msgs[{msg}].bearing", "out": "out->{cname}", "emit": "emit->{cname}{index}"}

    def sym_stored(self, e: Sym):
        if e.slot in ("state", "seed"):
            return f"s->{e.slot}"
        member = f"prev_{e.name}" if e.slot == "prevlet" else cname(e.name)
        return f"s->{member}{self.index(e)}"

    def seed(self):
        return "s->seed"

    # -- statements --
    def s_decl(self, s: Decl):
        arr = f"[{self.K(s.family)}]" if s.family else ""
        return [f"{CTYPE[s.type]} {self.expr(s.target)}{arr};"]

    def s_divguard(self, s: DivGuard):
        sp = self.prog.sites[s.site]
        return [f"if ({self.expr(s.divisor)} == 0.0) return {self.code_base + s.site + 1};  "
                f"{self.comment(f'division by zero at {where(sp)}:{sp.col}')}"]

    def body(self, stmts: list) -> list[str]:
        """Statements, with ``(void)x;`` after locals the tick never reads (-Wunused)."""
        used = reads(stmts)
        out = []
        for s in stmts:
            lines = self.stmts([s])
            if isinstance(s, (Set, Decl)) and (getattr(s, "decl", None) or isinstance(s, Decl)) \
                    and s.target.index is None and (s.target.kind, s.target.name) not in used:
                lines.append(f"(void){self.expr(s.target)};")
            out += lines
        return out

    # ---- the header ----
    def header(self) -> str:
        m, p, P = self.m, self.p, self.P
        files = ", ".join(m.files) if m.files else m.name
        out = [f"/* Generated by endocrine {__version__} (C codegen {CODEGEN_VERSION}) from {c_comment(files)}.",
               f" * Model {c_comment(m.name)}: {c_comment(m.doc or '')}",
               " * Do not edit; regenerate with `endocrine compile --target c`. C99 (and C++11), no allocation,",
               " * the C standard library only. See docs/embedding.md. */",
               f"#ifndef ENDOCRINE_{P}_H", f"#define ENDOCRINE_{P}_H", "",
               "#include <math.h>", "#include <stddef.h>", "#include <stdint.h>", ""]
        for f in m.families:
            size = len(f.members) if f.members is not None else DEFAULT_FAMILY_SIZE
            note = "declared in the model" if f.members is not None else "given by the host (override with -D)"
            out += [f"#ifndef {self.K(f.name)}", f"#define {self.K(f.name)} {size}  /* family {f.name}: {note} */",
                    "#endif"]
        out += [f"#define {P}_N_STATES {len(m.states)}"]
        for k, s in enumerate(m.states):
            out.append(f"#define {P}_STATE_{c_macro_part(s.name)} {k}  /* behaviour {s.behaviour} */")
        out.append("")
        out += self.structs()
        out += self.helpers()
        out += self.params_functions()
        out += self.init_function()
        out += self.check_inputs()
        out += self.step()
        n_sites = len(self.prog.sites) + len(self.update_sites)
        sites = list(self.prog.sites) + list(self.update_sites)
        cases = [f"    case {k + 1}: return {c_string(f'{sp.file}:{sp.line}:{sp.col}')};" for k, sp in enumerate(sites)]
        out += ["", "/* where the error code a step or update_params returned happened (a division by zero): "
                "\"file:line:col\" */", f"static inline const char *{p}_error_where(int code) {{"]
        out += (["    switch (code) {"] + cases + ["    default: return \"\";", "    }"]) if n_sites else \
            ["    (void)code;", "    return \"\";"]
        out += ["}", "", f"#endif  /* ENDOCRINE_{P}_H */", ""]
        return "\n".join(out)

    def field(self, t, name, family=None, comment=""):
        arr = f"[{self.K(family)}]" if family else ""
        return f"    {t} {name}{arr};" + (f"  {self.comment(comment)}" if comment else "")

    def struct(self, what: str, name: str, fields: list[str]) -> list[str]:
        return [self.comment(what), "typedef struct {"] + (fields or ["    char unused;"]) + [f"}} {self.p}_{name};", ""]

    def structs(self) -> list[str]:
        m, L = self.m, self.layout
        doc = lambda d: f": {d}" if d else ""
        params = [self.field("double", cname(q.name), None, where(q.span) + (f" {q.doc}" if q.doc else ""))
                  for q in m.params]
        params += [self.field("double", f"c{k}", None, f"derived, {where(e.span)}") for k, e in enumerate(L.consts)]
        state = [self.field("double", cname(h.name), h.family, f"hormone, {where(h.span)}") for h in m.hormones]
        state += [self.field(c_type(x.type), cname(x.name), None, f"memory, {where(x.span)}") for x in m.memories]
        state += [self.field(c_type(s.dtype), f"prev_{s.name}", s.family, "previous tick's value")
                  for s in L.F if s.kind == "prevlet"]
        state += ["    int32_t state;", "    uint64_t seed;"]
        inputs = []
        for s in L.X:
            rng = f" in {s.lo:g}..{s.hi:g}" if s.lo is not None and s.hi is not None else ""
            ty = "int32_t" if s.whole else c_type(s.dtype)
            inputs.append(self.field(ty, cname(s.name), None, f"{'int' if s.whole else s.dtype}{rng}{doc(s.doc)}"))
        outputs = [self.field(c_type(s.dtype), cname(s.name), None, s.dtype) for s in L.O] + ["    int32_t state;"]
        message = [self.field("double", cname(em.name), em.family, where(em.span)) for em in m.emits]
        return (self.struct("parameters (defaults in _default_params), then constants derived from them", "params", params)
                + self.struct("one robot's state between ticks", "state", state)
                + self.struct("this tick's inputs (booleans as 0/1, family members as 0..K-1)", "inputs", inputs)
                + self.struct("outputs to the host; `state` indexes the behaviours above", "outputs", outputs)
                + self.struct("the message a robot broadcasts each tick (what it emits)", "message", message)
                + ["/* one message received this tick: the sender's last emitted message, its distance (cm)",
                   " * and bearing (radians, positive to the left) */",
                   f"typedef struct {{ {self.p}_message fields; double distance; double bearing; }} {self.p}_received;", ""])

    def helpers(self) -> list[str]:
        p = self.p
        out = ["/* the builtins with a body, printed from the table (endocrine/lang/builtins.py) */"]
        for f in self.builtin_helpers():
            out += f
        out.append("/* counter-based random numbers (splitmix64): the same on every target */")
        for f in self.random_helpers():
            out += f
        return out + seeding(p) + [""]

    def params_functions(self) -> list[str]:
        from endocrine.lang.analysis import param_values
        p, m = self.p, self.m
        defaults = param_values(m)
        body = [f"p->{cname(q.name)} = {self.float_lit(defaults[q.name])};  {self.comment(where(q.span))}"
                for q in m.params]
        body.append(f"(void){p}_update_params(p);")
        lw = self._constants()
        consts = []
        for k, e in enumerate(lw.layout.consts):       # lowering.params_program, on the shared lowering
            stmts, x = lw.ex(e, Env())
            consts.append((k, stmts, to_float(x)))
        self.update_sites, lw.sites = lw.sites, []
        upd = []
        saved = self.prog
        self.prog = Program(m, self.layout, [], [], self.update_sites, [], {}, False)
        self.code_base = len(saved.sites)
        for k, stmts, x in consts:
            upd += self.stmts(stmts) + [f"p->c{k} = {unwrap(self.expr(x))};  {self.comment(where(self.layout.consts[k].span))}"]
        self.prog, self.code_base = saved, 0
        return [f"static inline int {p}_update_params({p}_params *p);", "",
                "/* the model's parameter defaults */", f"static inline void {p}_default_params({p}_params *p) {{"] + \
            indent(body) + ["}", "",
                            "/* recompute the derived constants after changing a parameter: 0, or a division's error code */",
                            f"static inline int {p}_update_params({p}_params *p) {{"] + \
            indent(upd + ["(void)p;", "return 0;"]) + ["}", ""]

    def init_function(self) -> list[str]:
        p, m = self.p, self.m
        body = []
        lw = self._constants()        # one lowering for every initial value (one per value was quadratic)

        def constant(e):
            s, x = lw.ex(e, Env())
            assert not s, "initial values are literals and parameters"
            return x
        for h in m.hormones:
            x = unwrap(self.expr(constant(h.init if h.init is not None else h.lo)))
            n = cname(h.name)
            body.append(f"for (int k = 0; k < {self.K(h.family)}; ++k) s->{n}[k] = {x};" if h.family else f"s->{n} = {x};")
        for mem in m.memories:
            x = unwrap(self.expr(constant(mem.init)))
            body.append(f"s->{cname(mem.name)} = {'(int32_t)' if mem.type.startswith('index:') else ''}({x});")
        for s_ in self.layout.F:
            if s_.kind == "prevlet":
                n = f"prev_{s_.name}"
                body.append(f"for (int k = 0; k < {self.K(s_.family)}; ++k) s->{n}[k] = 0;" if s_.family else f"s->{n} = 0;")
        body += [f"s->state = {self.layout.initial};", "s->seed = seed;"]
        return ["/* a robot's initial state; seed: its own random stream (see _robot_seed) */",
                f"static inline void {p}_init({p}_state *s, const {p}_params *p, uint64_t seed) {{", "    (void)p;"] + \
            indent(body) + ["}", ""]

    def check_inputs(self) -> list[str]:
        p = self.p
        body = []
        for k, s in enumerate(self.layout.X):
            v = f"in->{cname(s.name)}"
            if s.dtype == "bool":
                bad = f"!({v} == 0.0 || {v} == 1.0)"
            elif s.dtype.startswith("index:"):
                bad = f"{v} < 0 || {v} >= {self.K(s.dtype[6:])}"
            elif s.whole:
                if s.lo is None or s.hi is None:
                    continue                              # an int is always a whole number
                bad = f"{v} < {self.float_lit(s.lo)} || {v} > {self.float_lit(s.hi)}"
            else:
                bad = f"!isfinite({v})"
                if s.lo is not None and s.hi is not None:
                    bad += f" || {v} < {self.float_lit(s.lo)} || {v} > {self.float_lit(s.hi)}"
            body.append(f"if ({bad}) return {k + 1};  {self.comment(s.name)}")
        return ["/* 0 when this tick's inputs are admissible (the checks Python's step makes), else the 1-based",
                " * number of the first bad field. A step does not call it (see the top of this file). */",
                f"static inline int {p}_check_inputs(const {p}_inputs *in) {{"] + indent(body + ["(void)in;", "return 0;"]) + \
            ["}", ""]

    def step(self) -> list[str]:
        p = self.p
        head = ["(void)tick; (void)msgs; (void)n_received; (void)in; (void)p; (void)out; (void)emit;"]
        head += self.stmts(self.prog.scratch)
        body = head + self.body(self.prog.body) + ["out->state = s->state;", "return 0;"]
        sig = (f"static inline int {p}_step({p}_state *s, const {p}_params *p, const {p}_inputs *in, "
               f"const {p}_received *msgs, size_t n_received, int64_t tick, {p}_outputs *out, {p}_message *emit)")
        return ["/* one tick for one robot; returns 0, or an error code: <model>_error_where(code) says where */",
                sig + " {"] + indent(body) + ["}"]


def seeding(p: str) -> list[str]:
    """:func:`endocrine.lang.builtins.robot_seeds` in C: numpy's SeedSequence(seed,
    spawn_key=(k,)).generate_state(1, uint64) (its constants: :data:`.builtins.SEEDSEQ`), then
    the robot's mix: robot i of replicate k gets the seed Python's ``init(n, seed, replicates)``
    gives it (tests/test_c_target.py compares them)."""
    q = SEEDSEQ
    x = lambda name: f"0x{q[name]:08x}u"
    return [
        f"static inline uint32_t {p}_ss_hashmix(uint32_t v, uint32_t *h) {{",
        f"    v ^= *h; *h *= {x('MULT_A')}; v *= *h; v ^= v >> {q['XSHIFT']}; return v;", "}",
        f"static inline uint32_t {p}_ss_mix(uint32_t x, uint32_t y) {{",
        f"    uint32_t r = {x('MIX_MULT_L')} * x - {x('MIX_MULT_R')} * y; r ^= r >> {q['XSHIFT']}; return r;", "}",
        "/* robot i's seed in replicate k of a run with this seed (as endocrine.backend.runtime.robot_seeds) */",
        f"static inline uint64_t {p}_replicate_robot_seed(uint64_t seed, uint32_t k, uint64_t i) {{",
        "    uint32_t ent[5]; int n = 0, j, d;",
        f"    uint32_t pool[4], h = {x('INIT_A')}, hb = {x('INIT_B')}, w[2];",
        "    ent[n++] = (uint32_t)seed;",
        "    if (seed >> 32) ent[n++] = (uint32_t)(seed >> 32);",
        "    while (n < 4) ent[n++] = 0;   /* a spawn key pads the entropy to the pool size */",
        "    ent[n++] = k;",
        f"    for (j = 0; j < 4; ++j) pool[j] = {p}_ss_hashmix(ent[j], &h);",
        f"    for (j = 0; j < 4; ++j) for (d = 0; d < 4; ++d) if (j != d) pool[d] = {p}_ss_mix(pool[d], {p}_ss_hashmix(pool[j], &h));",
        f"    for (j = 4; j < n; ++j) for (d = 0; d < 4; ++d) pool[d] = {p}_ss_mix(pool[d], {p}_ss_hashmix(ent[j], &h));",
        f"    for (j = 0; j < 2; ++j) {{ uint32_t v = pool[j] ^ hb; hb *= {x('MULT_B')}; v *= hb; v ^= v >> {q['XSHIFT']}; w[j] = v; }}",
        f"    return {p}_mix64(((uint64_t)w[1] << 32 | w[0]) ^ {p}_mix64(i + UINT64_C(0x{GOLDEN:X})));",
        "}",
        "/* robot i's seed, as Python's init(n_robots, seed=seed) gives it */",
        f"static inline uint64_t {p}_robot_seed(uint64_t seed, uint64_t i) {{ return {p}_replicate_robot_seed(seed, 0, i); }}",
    ]


def generate_c(m: ir.Model) -> tuple[str, dict]:
    """(header, operations per tick and per received message at the default family sizes)."""
    from endocrine._gc import few_collections
    from endocrine.backend.lowering import count_ops
    with few_collections():
        lw = Lowering(m)
        fresh = copy.copy(lw)           # the model's layout, constants and order, computed once
        prog = lw.tick()
        sizes = {f.name: len(f.members) if f.members is not None else DEFAULT_FAMILY_SIZE for f in m.families}
        return CPrinter(prog, fresh).header(), count_ops(prog, sizes)


def error_sites(m: ir.Model) -> list:
    """The spans of the error codes 1, 2, ... (step's divisions, then update_params')."""
    return list(lower(m).sites) + list(params_program(m)[1])

__all__ = ["CPrinter", "cname", "c_type", "error_sites", "generate_c", "py", "walk"]
