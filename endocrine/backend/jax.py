"""The JAX target (optional extra ``jax``): a printer of the shared lowering and a registry entry.

The generated module defines ``make(families, off)``, which returns ``robot(tick, P, F, I, X,
EPm, md, mb, valid)``: one robot's tick as a pure function of float64/int64 arrays (its column
of the batch arrays of :mod:`endocrine.backend.runtime`; ``EPm[j]`` the emitted fields of the sender of
its message slot ``j``, ``md``/``mb`` distance and bearing, ``valid`` which slots hold a
message), returning ``(F, I, O, EN, err, chk)``: the new columns, the first division's error
code (0 for none) and the checked-mode code. ``batch(robot)`` is it ``jax.vmap``-ed over robots
and ``jax.jit``-ed; vmap it again over replicates (examples/jax_host.py).

Statements print as straight-line code: a branch's statements run under a *predicate* (an
assignment is ``jnp.where(pred, new, old)``, a division's error fires only where its branch is
taken), a family loop unrolls (family sizes are static), a loop over received messages is a
``lax.fori_loop`` over padded slots whose carry is what the loop assigns. float64 throughout
(``jax_enable_x64``). ``endocrine verify --target jax`` checks it against the reference. One
difference from the other targets: XLA on a CPU flushes subnormal numbers (below 2.2e-308 in
magnitude) to zero in most operations, so a value that small may be 0 here
(``tests/test_builtins.py`` checks that this is the only difference).
"""
from __future__ import annotations

import importlib.util
import sys
import threading

import numpy as np

from endocrine._version import __version__

from endocrine.lang import ir
from endocrine.backend.layout import KE, KERR
from endocrine.backend.lowering import Decl, DivGuard, Finite, If, Lit, MsgLoop, Program, Set, Sym, lower, walk, where
from endocrine.backend.names import py
from endocrine.backend.numba import ROW_PREFIX, NumbaPrinter, prelude
from endocrine.backend.printer import indent, unwrap
from endocrine.backend.registry import Target

CODEGEN_VERSION = "1"
DTYPE = {"float": "jnp.float64", "bool": "jnp.bool_", "int": "jnp.int64"}


def _missing():
    try:
        found = importlib.util.find_spec("jax") is not None
    except (ImportError, ValueError):
        found = False
    return None if found else "JAX is not installed (pip install 'endocrine[jax]')"


class JaxPrinter(NumbaPrinter):
    target = "jax"
    INF, NAN = "jnp.inf", "jnp.nan"
    U64, LIBM = "jnp.uint64", "jnp."

    def to_u64(self, x):
        return f"jnp.asarray({x}).astype(jnp.uint64)"

    def seed_to_u64(self, x):
        return f"lax.bitcast_convert_type(jnp.asarray({x}, jnp.int64), jnp.uint64)"

    def u64_to_float(self, x):
        return f"({x}).astype(jnp.float64)"

    SYMS = {**NumbaPrinter.SYMS, "input": "X[{xrow}]", "stored": "{arr}[{row}]", "field": "EPm[{msg}, {row}]"}

    def __init__(self, prog: Program):
        super().__init__(prog)
        self.pred: str | None = None       # the predicate the current statements run under
        self.n = 0

    def fresh(self, stem: str) -> str:
        self.n += 1
        return f"_{stem}{self.n}"

    # -- expressions: no Python control flow on traced values --
    def not_(self, x):
        return f"jnp.logical_not({x})"

    def e_bin(self, e):
        if e.op in ("and", "or"):
            return f"jnp.logical_{e.op}({self.expr(e.a)}, {self.expr(e.b)})"
        return super().e_bin(e)

    def e_cond(self, e):
        return f"jnp.where({self.expr(e.c)}, {self.expr(e.a)}, {self.expr(e.b)})"

    def bool_to_float(self, x):
        return f"jnp.where({x}, 1.0, 0.0)"

    def int_to_float(self, x):
        return f"jnp.asarray({x}, jnp.float64)"

    def to_int(self, x):
        return f"jnp.asarray({x}).astype(jnp.int64)"

    def seed(self):
        return "I[r_seed]"

    # -- statements under a predicate --
    def guarded(self, new: str, old: str) -> str:
        return new if self.pred is None else f"jnp.where({self.pred}, {new}, {old})"

    def assign(self, target: Sym, value, decl):
        v = unwrap(self.expr(value))
        if target.kind in ("stored", "out", "emit"):
            arr = {"stored": "In" if target.slot == "state" or target.type == "int" else "Fn", "out": "O", "emit": "EN"}[target.kind]
            idx = (str(self.o_rows[target.name]) if target.kind == "out" else
                   self.row("emit" if target.kind == "emit" else target.slot, target.name, target.index))
            return f"{arr} = {arr}.at[{idx}].set({self.guarded(v, f'{arr}[{idx}]')})"
        t = self.expr(target)
        if target.index is not None:                      # an element of a family's array
            base = t[:t.index("[")]
            return f"{base} = {base}.at[{self.expr(target.index)}].set({self.guarded(v, t)})"
        if decl:                                          # new here: used only under this predicate
            return f"{t} = jnp.asarray({v}, {DTYPE[decl]})"
        return f"{t} = {self.guarded(v, t)}"

    def s_decl(self, s: Decl):
        shape = f"({self.family_size(s.family)},)" if s.family else "()"
        return [f"{self.expr(s.target)} = jnp.zeros({shape}, {DTYPE[s.type]})"]

    def under(self, cond: str, body: list) -> list[str]:
        c = self.fresh("p")
        line = f"{c} = {cond if self.pred is None else f'jnp.logical_and({self.pred}, {cond})'}"
        saved, self.pred = self.pred, c
        try:
            return [line] + self.stmts(body)
        finally:
            self.pred = saved

    def s_if(self, s: If):
        if isinstance(s.cond, Lit):
            return self.stmts(s.then if s.cond.value else s.other)
        c = self.fresh("c")
        out = [f"{c} = {unwrap(self.expr(s.cond))}"] + self.under(c, s.then)
        return out + (self.under(f"jnp.logical_not({c})", s.other) if s.other else [])

    def s_divguard(self, s: DivGuard):
        hit = f"jnp.logical_and({self.expr(s.divisor)} == 0.0, err == 0)"
        return [f"err = jnp.where({hit if self.pred is None else f'jnp.logical_and({self.pred}, {hit})'}, "
                f"{s.site + 1}, err)  {self.comment('division by zero at ' + where(self.prog.sites[s.site]))}"]

    def s_finite(self, s: Finite):
        v = self.expr(s.value)
        hit = f"jnp.logical_and(jnp.logical_not(jnp.isfinite({v})), chk == 0)"
        if self.pred is not None:
            hit = f"jnp.logical_and({self.pred}, {hit})"
        code = 4 * (s.vid + 1)             # the value's id and the kind in one number (kinds are below 4)
        return [f"chk = jnp.where({hit}, jnp.where(jnp.isnan({v}), {code + KERR['nan']}, {code + KERR['inf']}), chk)"]

    def s_msgloop(self, s: MsgLoop):
        declared = {(x.target.kind, x.target.name) for x in walk(s.body)
                    if isinstance(x, Decl) or (isinstance(x, Set) and x.decl)}
        carried = []
        for x in walk(s.body):
            if isinstance(x, Set) and not x.decl and x.target.kind not in ("stored", "out", "emit"):
                key = (x.target.kind, x.target.name)
                if key not in declared and key not in carried:
                    carried.append(key)
        names = [self.expr(Sym(k, n)) for k, n in carried] + ["err", "chk"]
        j, fn = self.expr(s.var), self.fresh("msgs")
        carry = ", ".join(names)
        body = [f"{carry} = _carry"] + self.under(f"valid[{j}]", s.body) + [f"return ({carry})"]
        return [f"def {fn}({j}, _carry):"] + indent(body) + [f"{carry} = lax.fori_loop(0, md.shape[0], {fn}, ({carry}))"]

    # -- the module --
    def module(self) -> str:
        m, L = self.m, self.layout
        src = ", ".join(m.files) if m.files else m.name
        head = [self.comment(f"Generated by endocrine {__version__} (JAX codegen {CODEGEN_VERSION}) from {src}"),
                self.comment(f"model {m.name}: do not edit; regenerate with `endocrine compile --target jax`."),
                "import jax", "import jax.numpy as jnp", "from jax import lax", "",
                'jax.config.update("jax_enable_x64", True)'] + prelude(self, None) + ["", ""]
        mk = [f"{self.family_size(f)} = families[{k}]" for k, f in enumerate(L.families)]
        for s in L.slot_order():
            name = f"r_{s.kind}" if s.kind in ("state", "seed") else py(ROW_PREFIX[s.kind], s.name)
            mk.append(f"{name} = off[{s.index}]")
        body = [f"{py('p', p)} = P[{k}]" for k, p in enumerate(L.params)]
        body += [f"c{k} = P[{len(L.params) + k}]" for k in range(len(L.consts))]
        body += ["Fn, In = F, I", f"O = jnp.zeros({len(L.O)})", "EN = jnp.zeros(EPm.shape[1])",
                 "err = jnp.asarray(0, jnp.int64)", "chk = jnp.asarray(0, jnp.int64)"]
        body += self.stmts(self.prog.scratch) + self.stmts(self.prog.body)
        body.append("return Fn, In, O, EN, err, chk")
        mk += ["", "def robot(tick, P, F, I, X, EPm, md, mb, valid):"] + indent(body) + ["", "return robot"]
        out = head + ["def make(families, off):",
                      '    """One robot\'s tick for these family sizes and rows (static ints)."""'] + indent(mk)
        out += ["", "", "def batch(robot):",
                '    """The tick of a batch: arrays (rows, n) and messages (n, M); jit-ed, vmap-ed over robots."""',
                "    return jax.jit(jax.vmap(robot, in_axes=(None, None, 1, 1, 1, 0, 0, 0, 0), out_axes=(1, 1, 1, 1, 0, 0)))"]
        return "\n".join(out) + "\n"


def generate(m: ir.Model, checked: bool = False) -> tuple[str, Program]:
    prog = lower(m, checked)
    return JaxPrinter(prog).module(), prog


_LOCK = threading.RLock()


def jax_module(m: ir.Model, checked: bool = False):
    """(module, source, program): the generated module, written to the kernel cache and imported."""
    import hashlib
    from endocrine.backend.cache import cache_dir
    source, prog = generate(m, checked)
    key = hashlib.sha256(source.encode()).hexdigest()[:24]
    with _LOCK:
        name = f"endocrine_jax_{key}"
        mod = sys.modules.get(name)
        if mod is None:
            path = cache_dir() / f"jax_{key}.py"
            if not path.is_file() or path.read_text(encoding="utf-8") != source:
                path.write_text(source, encoding="utf-8")
            spec = importlib.util.spec_from_file_location(name, path)
            mod = importlib.util.module_from_spec(spec)
            sys.modules[name] = mod
            spec.loader.exec_module(mod)
    return mod, source, prog


class JaxKernel:
    """The runtime's kernel signature over the JAX batch function (NumPy in, NumPy out)."""

    def __init__(self, m: ir.Model, checked: bool = False):
        self.mod, self.source, self.prog = jax_module(m, checked)
        self.layout = self.prog.layout
        self.fns: dict = {}

    def batch_fn(self, fam, off):
        key = (tuple(int(k) for k in fam), tuple(int(o) for o in off))
        if key not in self.fns:
            self.fns[key] = self.mod.batch(self.mod.make(*key))
        return self.fns[key]

    def __call__(self, n, tick, P, F, I, X, O, EP, EN, off, fam, mo, ms, md, mb, err):
        counts = mo[1:] - mo[:-1]
        most = int(counts.max()) if n else 0
        M = 1 << max(0, (max(most, 1) - 1).bit_length())          # pad to a power of two: few shapes to trace
        slot = np.arange(M)
        valid = slot[None, :] < counts[:, None]
        e = np.where(valid, mo[:-1, None] + slot[None, :], 0)
        if len(ms) == 0:
            e = np.zeros_like(e)
            src, dist, bear = np.zeros_like(e), np.zeros(e.shape), np.zeros(e.shape)
        else:
            src, dist, bear = ms[e], md[e], mb[e]
        EPm = np.moveaxis(EP[:, src], 0, -1) if EP.shape[0] else np.zeros((n, M, 0))
        Fn, In, On, ENn, errs, chk = self.batch_fn(fam, off)(tick, P, F, I, X, EPm, dist, bear, valid)
        errs, chk = np.asarray(errs), np.asarray(chk)
        if errs.any():
            sp = self.prog.sites[int(errs[np.nonzero(errs)[0][0]]) - 1]
            raise ZeroDivisionError(f"{sp.file}:{sp.line}:{sp.col}: division by zero")
        if chk.any():
            r = int(np.nonzero(chk)[0][0])
            code = int(chk[r])
            err[KE["robot"]], err[KE["tick"]], err[KE["value"]], err[KE["kind"]] = r, tick, code // 4 - 1, code % 4
            return
        F[:] = np.asarray(Fn)
        I[:] = np.asarray(In)
        O[:] = np.asarray(On)
        EN[:] = np.asarray(ENn)


def controller(m: ir.Model, params=None, checked: bool = False, families=None):
    from endocrine.backend.runtime import Controller
    k = JaxKernel(m, checked)
    return Controller(m, k, "jax", params, checked=checked, source=k.source, spans=k.prog.values)


TARGET = Target("jax", "a JAX module (float64; jit- and vmap-able over robots and replicates)", controller,
                source=lambda m, checked=False: generate(m, checked)[0], output="file", suffix="_jax.py",
                missing=_missing)
