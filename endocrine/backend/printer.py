"""Printers: target-neutral statements (:mod:`.lowering`) as source text.

:class:`Printer` walks statements and expressions, dispatching on the node kind, and asks a
few hooks for syntax (operators, literals, blocks, comments) and for the spelling of each kind
of name; a target overrides only those (as Brian2's renderers and sqlglot's generators do).
:class:`PythonPrinter` is Python's syntax (the Numba and JAX targets build on it); the C
printer is in :mod:`.c`.

Built-in functions come from the table (:mod:`.builtins`) and nothing here or in a target names
one: a library function prints as the target's spelling of that C99 function
(:meth:`Printer.libm`), a builtin with a body as a call of a helper function that
:meth:`Printer.builtin_helpers` prints from the body; :meth:`Printer.random_helpers` prints
splitmix64 from its steps and constants. A target gives syntax only (function definitions,
uint64 literals and casts).
"""
from __future__ import annotations

from endocrine.lang.builtins import BUILTINS, GOLDEN, INV_2_53, MIX64_STEPS, SITE_MUL, UNIFORM_SHIFT, rand_index_body, with_body
from endocrine.backend.lowering import Bin, Call, Cast, Comment, Cond, Decl, DivGuard, Finite, If, Lit, Loop, MsgLoop, Program, Rand, \
    Set, Sym, Un
from endocrine.backend.names import cname, py, py_comment

INDENT = "    "

# local names of a tick, per kind: "<prefix>_<model name>" (docs/language.md, "Names in generated code")
LOCAL_PREFIX = {"x": "x", "hprev": "hp", "let": "l", "mem0": "m0", "mem1": "m1", "done": "dn"}


def unwrap(text: str) -> str:
    """``(a + b)`` as ``a + b`` when the outer parentheses enclose all of it."""
    if not (text.startswith("(") and text.endswith(")")):
        return text
    depth = 0
    for i, ch in enumerate(text):
        depth += ch == "("
        depth -= ch == ")"
        if depth == 0 and i < len(text) - 1:
            return text
    return text[1:-1]


def indent(lines: list[str], n: int = 1) -> list[str]:
    pad = INDENT * n
    return [pad + line if line else line for line in lines]


class Printer:
    target = ""                      # the target's name
    OPS = {"+": "+", "-": "-", "*": "*", "/": "/", "**": "**", "<": "<", "<=": "<=", ">": ">", ">=": ">=",
           "==": "==", "!=": "!="}

    def __init__(self, prog: Program):
        self.prog = prog
        self.m = prog.model
        self.layout = prog.layout
        self.x_rows = {s.name: s.index for s in self.layout.X}
        self.o_rows = {s.name: s.index for s in self.layout.O}

    # ---- expressions ----
    def expr(self, e) -> str:
        return getattr(self, "e_" + type(e).__name__.lower())(e)

    def e_lit(self, e: Lit) -> str:
        if e.type == "bool":
            return self.TRUE if e.value else self.FALSE
        if e.type == "int":
            return str(int(e.value))
        return self.float_lit(float(e.value))

    def float_lit(self, v: float) -> str:
        if v != v:
            return self.NAN
        if v in (float("inf"), float("-inf")):
            return self.INF if v > 0 else f"(-{self.INF})"
        r = repr(v)
        return r if ("." in r or "e" in r) else r + ".0"

    def e_un(self, e: Un) -> str:
        x = self.expr(e.x)
        return self.not_(x) if e.op == "not" else f"(-{x})"

    def e_bin(self, e: Bin) -> str:
        a, b = self.expr(e.a), self.expr(e.b)
        if e.op in ("and", "or"):
            return f"({a} {self.AND if e.op == 'and' else self.OR} {b})"
        if e.op == "**":
            return self.power(a, b)
        return f"({a} {self.OPS[e.op]} {b})"

    def power(self, a: str, b: str) -> str:
        return f"({a} ** {b})"

    def e_call(self, e: Call) -> str:
        b = BUILTINS[e.func]
        args = ", ".join(self.expr(a) for a in e.args)
        if b.libm is not None:
            return f"{self.libm(b.libm)}({args})"
        return f"{self.helper_name(b.name)}({args})"

    # ---- the builtins' helper functions and the random numbers, from the table ----
    def builtin_helpers(self) -> list[list[str]]:
        """One function definition per builtin with a body (in the table's order)."""
        out = []
        for b in with_body():
            body = self.expr(b.expression())
            out.append(self.function(self.helper_name(b.name), [("float", p) for p in b.params], "float",
                                     [self.comment(f"{b.name}: {b.doc}")], unwrap(body)))
        return out

    def random_helpers(self) -> list[list[str]]:
        """splitmix64's finaliser (from :data:`.builtins.MIX64_STEPS`), the counter-based
        uniform number of a robot's seed, a tick and a call site, and random_index's member."""
        mix = self.helper_name("mix64")
        steps = [self.statement(f"z = z ^ (z >> {self.shift(v)})" if op == "xorshift" else f"z = z * {self.u64(v)}")
                 for op, v in MIX64_STEPS]
        key = f"{self.to_u64('tick')} * {self.u64(GOLDEN)} + {self.to_u64('site')} * {self.u64(SITE_MUL)}"
        word = f"{mix}({self.seed_to_u64('seed')} ^ {mix}(key)) >> {self.shift(UNIFORM_SHIFT)}"
        return [self.function(mix, [("u64", "z")], "u64", steps, "z"),
                self.function(self.helper_name("uniform"), [("u64", "seed"), ("i64", "tick"), ("int", "site")], "float",
                              [self.comment("counter-based: the same numbers for a robot, tick and call site on every target"),
                               self.statement(self.declare("key", "u64") + f" = {key}")],
                              f"{self.u64_to_float(word)} * {INV_2_53}"),
                self.function(self.helper_name("rand_index"), [("float", "u"), ("int", "k")], "int",
                              [self.comment(f"random_index: {BUILTINS['random_index'].doc}")],
                              unwrap(self.expr(rand_index_body(Sym("arg", "u"), Sym("arg", "k", type="int")))))]

    def e_rand(self, e: Rand) -> str:
        u = f"{self.helper_name('uniform')}({self.seed()}, tick, {e.site})"
        return u if e.family is None else f"{self.helper_name('rand_index')}({u}, {self.family_size(e.family)})"

    def seed(self) -> str:
        """The robot's seed in the tick."""
        raise NotImplementedError

    # syntax of the helpers (every target gives these)
    def helper_name(self, name: str) -> str:
        return f"_{name}"

    def libm(self, name: str) -> str:
        """The target's name of the C99 math function ``name``."""
        raise NotImplementedError

    def function(self, name: str, params: list[tuple[str, str]], ret: str, lines: list[str], value: str) -> list[str]:
        """A function definition: params (type, name) with types float | u64 | i64 | int."""
        raise NotImplementedError

    def u64(self, v: int) -> str:
        raise NotImplementedError

    def shift(self, v: int) -> str:
        return self.u64(v)

    def to_u64(self, x: str) -> str:
        raise NotImplementedError

    def seed_to_u64(self, x: str) -> str:
        return self.to_u64(x)

    def u64_to_float(self, x: str) -> str:
        raise NotImplementedError

    def e_cast(self, e: Cast) -> str:
        x = self.expr(e.x)
        if e.to == "bool":
            return f"({x} != 0.0)"
        if e.to == "int":
            return self.to_int(x)
        return self.bool_to_float(x) if e.x.type == "bool" else self.int_to_float(x)

    # how each kind of name is spelt: a format over the fields of _Fields (or a sym_<kind> method)
    SYMS = {"loop": "k{name}", "st0": "st0", "st1": "st1", "fired": "fired", "arg": "{name}"}

    def e_sym(self, e: Sym) -> str:
        spell = self.SYMS.get(e.kind)
        if spell is not None:
            return spell.format_map(_Fields(self, e))
        return getattr(self, "sym_" + e.kind)(e)

    def row(self, slot: str, name: str, index) -> str:
        raise NotImplementedError

    def index(self, e: Sym) -> str:
        return "" if e.index is None else f"[{self.expr(e.index)}]"

    def local(self, e: Sym) -> str:
        """A local of the tick: ``<prefix>_<name>``, or an array for a family's values."""
        if e.family:
            return py("t" + LOCAL_PREFIX.get(e.kind, e.kind[0]), e.name) + self.index(e)
        return py(LOCAL_PREFIX.get(e.kind, e.kind[0]), e.name)

    sym_x = sym_hprev = sym_let = sym_mem0 = sym_mem1 = sym_done = local

    def sym_hnew(self, e: Sym) -> str:
        return (py("th", e.name) + self.index(e)) if e.family else py("h", e.name)

    # ---- statements ----
    def stmts(self, body: list) -> list[str]:
        out = []
        for s in body:
            out += getattr(self, "s_" + type(s).__name__.lower())(s)
        return out

    def s_comment(self, s: Comment) -> list[str]:
        return [self.comment(s.text)]

    def s_set(self, s: Set) -> list[str]:
        return [self.assign(s.target, s.value, s.decl)]

    def assign(self, target: Sym, value, decl) -> str:
        t = self.expr(target)
        if isinstance(value, Bin) and value.op in ("+", "-") and value.a == target:
            return self.statement(f"{t} {value.op}= {unwrap(self.expr(value.b))}")
        v = unwrap(self.expr(value))
        return self.statement(self.declare(t, decl) + f" = {v}" if decl else f"{t} = {v}")

    def s_if(self, s: If) -> list[str]:
        out = self.block(self.if_head(self.expr(s.cond)), self.stmts(s.then))
        if s.other:
            out = self.else_block(out, self.stmts(s.other))
        return out

    def s_loop(self, s: Loop) -> list[str]:
        return self.block(self.loop_head(self.expr(s.var), self.family_size(s.family)), self.stmts(s.body))

    def s_msgloop(self, s: MsgLoop) -> list[str]:
        head, first = self.msgloop_head(s.var, s.body)
        return self.block(head, first + self.stmts(s.body))

    # ---- hooks every target gives ----
    def s_decl(self, s: Decl) -> list[str]:
        raise NotImplementedError

    def s_divguard(self, s: DivGuard) -> list[str]:
        raise NotImplementedError

    def s_finite(self, s: Finite) -> list[str]:
        return []



class _Fields(dict):
    """The parts a name's spelling may use, computed when asked for."""

    def __init__(self, printer: Printer, e: Sym):
        super().__init__()
        self.p, self.e = printer, e

    def __missing__(self, key):
        p, e = self.p, self.e
        value = {
            "name": lambda: e.name,
            "cname": lambda: cname(e.name),
            "index": lambda: p.index(e),
            "msg": lambda: p.expr(e.msg),
            "msgname": lambda: e.msg.name,
            "xrow": lambda: p.x_rows[e.name],
            "orow": lambda: p.o_rows[e.name],
            "row": lambda: p.row("emit" if e.kind in ("field", "emit") else e.slot, e.name, e.index),
            "arr": lambda: "I" if e.slot == "state" or e.type == "int" else "F",
        }[key]()
        self[key] = value
        return value


class PythonPrinter(Printer):
    """Python syntax (Numba, JAX)."""
    TRUE, FALSE, AND, OR, INF, NAN = "True", "False", "and", "or", "math.inf", "math.nan"

    def not_(self, x: str) -> str:
        return f"(not {x})"

    def e_cond(self, e: Cond) -> str:
        return f"({self.expr(e.a)} if {self.expr(e.c)} else {self.expr(e.b)})"

    def bool_to_float(self, x: str) -> str:
        return f"(1.0 if {x} else 0.0)"

    def int_to_float(self, x: str) -> str:
        return f"float({x})"

    def to_int(self, x: str) -> str:
        return f"int({x})"

    def family_size(self, fam: str) -> str:
        return py("K", fam)

    def comment(self, text: str) -> str:
        return f"# {py_comment(text)}"

    def statement(self, text: str) -> str:
        return text

    def declare(self, target: str, type: str) -> str:
        return target

    def block(self, head: str, body: list[str]) -> list[str]:
        return [head + ":"] + indent(body or ["pass"])

    def else_block(self, if_lines: list[str], body: list[str]) -> list[str]:
        return if_lines + ["else:"] + indent(body)

    def if_head(self, cond: str) -> str:
        return f"if {unwrap(cond)}"

    def loop_head(self, var: str, count: str) -> str:
        return f"for {var} in range({count})"

    def s_decl(self, s: Decl) -> list[str]:
        return []       # Python needs no declarations; family arrays are scratch (see the targets)

    # -- helpers --
    U64 = "np.uint64"                # the uint64 constructor (JAX: jnp.uint64)
    LIBM = "np."                     # the C99 math functions: NumPy's ufuncs of the same names (IEEE)

    def libm(self, name: str) -> str:
        return self.LIBM + name

    def function(self, name, params, ret, lines, value):
        return [f"def {name}({', '.join(p for _, p in params)}):"] + indent(lines + [f"return {value}"])

    def u64(self, v: int) -> str:
        return f"{self.U64}({v})" if v < 256 else f"{self.U64}(0x{v:X})"

    def to_u64(self, x: str) -> str:
        return f"{self.U64}({x})"

    def u64_to_float(self, x: str) -> str:
        return f"float({x})"
