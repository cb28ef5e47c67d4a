"""The Numba target: a readable Python module with one ``numba.njit`` kernel per model, printed
from the shared lowering; the kernel has the batch signature of :mod:`endocrine.runtime` and is
compiled eagerly with an explicit signature, so other njit code (the simulator's loop) can call
it. The module is written to an on-disk cache keyed by a hash of the IR, the options and the
versions of endocrine, Numba, NumPy and Python, and compiled with ``cache=True``: a second
compile of the same model loads the machine code. The cache lives in ``$ENDOCRINE_CACHE_DIR``
(default ``~/.cache/endocrine``).
"""
from __future__ import annotations

import hashlib
import importlib.util
import os
import platform
import sys
import threading

import numpy as np

from .. import __version__, ir
from .builtins import GOLDEN, INV_2_53, M1, M2, SHIFTS, SITE_MUL
from .cache import cache_dir
from .lowering import Decl, DivGuard, Finite, Program, Rand, Sym, lower, where
from .names import py
from .printer import PythonPrinter, indent
from .registry import Target

CODEGEN_VERSION = "2"

SIGNATURE = ("void(int64, int64, float64[::1], float64[:, ::1], int64[:, ::1], float64[:, ::1], "
             "float64[:, ::1], float64[:, ::1], float64[:, ::1], int64[::1], int64[::1], int64[::1], "
             "int64[::1], float64[::1], float64[::1], int64[::1])")

ROW_PREFIX = {"hormone": "rh", "memory": "rm", "prevlet": "rp", "emit": "re"}


def prelude(decorate: str, np_name: str = "np") -> list[str]:
    """Helpers of a Python target: the builtins that need more than an expression, and the
    counter-based random numbers (splitmix64; the constants come from :mod:`.builtins`)."""
    u = f"{np_name}.uint64"
    fns = [
        ["def _min(a, b):", "    return b if b < a else a"],
        ["def _max(a, b):", "    return b if b > a else a"],
        ["def _clamp(x, lo, hi):", "    # min(max(x, lo), hi): hi when lo > hi; NaN passes through",
         "    return _min(_max(x, lo), hi)"],
        ["def _sign(x):", "    # 1, -1 or 0; NaN for NaN", "    return 1.0 if x > 0 else (-1.0 if x < 0 else (0.0 if x == 0 else x))"],
        ["def _mix64(z):",
         f"    z = (z ^ (z >> {u}({SHIFTS[0]}))) * {u}(0x{M1:X})",
         f"    z = (z ^ (z >> {u}({SHIFTS[1]}))) * {u}(0x{M2:X})",
         f"    return z ^ (z >> {u}({SHIFTS[2]}))"],
        ["def _uniform(seed, tick, site):",
         "    # counter-based: the same numbers for a robot, tick and call site on every target",
         f"    key = {u}(tick) * {u}(0x{GOLDEN:X}) + {u}(site) * {u}(0x{SITE_MUL:X})",
         f"    return float(_mix64({u}(seed) ^ _mix64(key)) >> {u}(11)) * {INV_2_53}"],
    ]
    out = []
    for f in fns:
        out += ["", "", decorate] + f
    return out


class NumbaPrinter(PythonPrinter):
    target = "numba"

    def __init__(self, prog: Program):
        super().__init__(prog)
        self.x_rows = {s.name: s.index for s in self.layout.X}
        self.o_rows = {s.name: s.index for s in self.layout.O}

    # -- names: stored values are rows of the batch arrays, robot r --
    def sym_param(self, e):
        return py("p", e.name)

    def sym_const(self, e):
        return f"c{e.name}"

    def sym_input(self, e):
        return f"X[{self.x_rows[e.name]}, r]"

    def row(self, slot: str, name: str, index) -> str:
        r = "r_state" if slot == "state" else py(ROW_PREFIX[slot], name)
        return r if index is None else f"{r} + {self.expr(index)}"

    def sym_stored(self, e: Sym):
        arr = "I" if e.slot == "state" or e.type == "int" else "F"
        return f"{arr}[{self.row(e.slot, e.name, e.index)}, r]"

    def sym_field(self, e: Sym):
        return f"EP[{self.row('emit', e.name, e.index)}, {self.sender(e.msg)}]"

    def sender(self, j: Sym) -> str:
        return f"_s{j.name}"

    def sym_distance(self, e):
        return f"md[{self.expr(e.msg)}]"

    def sym_bearing(self, e):
        return f"mb[{self.expr(e.msg)}]"

    def sym_out(self, e):
        return f"O[{self.o_rows[e.name]}, r]"

    def sym_emit(self, e):
        return f"EN[{self.row('emit', e.name, e.index)}, r]"

    def msgloop_head(self, j: Sym):
        v = self.expr(j)
        return f"for {v} in range(mo[r], mo[r + 1])", [f"{self.sender(j)} = ms[{v}]"]

    def e_rand(self, e: Rand) -> str:
        u = f"_uniform(I[r_seed, r], tick, {e.site})"
        if e.family is None:
            return u
        K = self.family_size(e.family)
        return f"min(int({u} * {K}), {K} - 1)"

    def s_divguard(self, s: DivGuard):
        sp = self.prog.sites[s.site]
        return [f"if {self.expr(s.divisor)} == 0.0:", f"    raise ZeroDivisionError({f'{sp.file}:{sp.line}:{sp.col}: division by zero'!r})"]

    def s_finite(self, s: Finite):
        v = self.expr(s.value)
        return [f"if not np.isfinite({v}):",
                f"    err[0] = r; err[1] = tick; err[2] = {s.vid}; err[3] = 1 if {v} != {v} else 2",
                "    return"]

    def scratch(self, d: Decl) -> str:
        dt = {"int": "np.int64", "bool": "np.bool_", "float": "np.float64"}[d.type]
        return f"{self.expr(d.target)} = np.empty({self.family_size(d.family)}, dtype={dt})"

    def module(self) -> str:
        m, L = self.m, self.layout
        src = ", ".join(m.files) if m.files else m.name
        head = [self.comment(f"Generated by endocrine {__version__} (codegen {CODEGEN_VERSION}) from {src}"),
                self.comment(f"model {m.name}: do not edit; regenerate with `endocrine compile --target numba`."),
                "import math", "import numpy as np", "from numba import njit", "", f"SIGNATURE = {SIGNATURE!r}"]
        head += prelude("@njit(cache=True, nogil=True, error_model='numpy')")
        head += ["", "", "@njit(SIGNATURE, cache=True, nogil=True, error_model='numpy', boundscheck=False)",
                 "def step(n, tick, P, F, I, X, O, EP, EN, off, fam, mo, ms, md, mb, err):"]
        body = ["# parameters"]
        body += [f"{py('p', p)} = P[{k}]" for k, p in enumerate(L.params)]
        body += [f"c{k} = P[{len(L.params) + k}]  {self.comment(where(e.span))}" for k, e in enumerate(L.consts)]
        body += [f"{self.family_size(f)} = fam[{k}]" for k, f in enumerate(L.families)]
        body.append("# rows of the state arrays")
        for s in L.slot_order():
            name = f"r_{s.kind}" if s.kind in ("state", "seed") else py(ROW_PREFIX[s.kind], s.name)
            body.append(f"{name} = off[{s.index}]")
        body += [self.scratch(d) for d in self.prog.scratch]
        body += self.block("for r in range(n)", self.stmts(self.prog.body))
        return "\n".join(head + indent(body)) + "\n"


def generate(m: ir.Model, checked: bool = False) -> tuple[str, list]:
    """(module source, checked-mode value ids -> (what, name, span))."""
    prog = lower(m, checked)
    return NumbaPrinter(prog).module(), prog.values


# ---- the kernel module, cached on disk ----
def cache_key(m: ir.Model, checked: bool) -> str:
    import numba
    h = hashlib.sha256()
    for part in (m.model_dump_json(), f"checked={checked}", __version__, CODEGEN_VERSION, numba.__version__,
                 np.__version__, platform.python_version(), platform.machine()):
        h.update(part.encode() + b"\0")
    return h.hexdigest()[:24]


_LOCK = threading.RLock()


def numba_module(m: ir.Model, checked: bool = False):
    """(module, source, value ids, cache hit?) for a model's Numba kernel (thread-safe)."""
    with _LOCK:
        key = cache_key(m, checked)
        source, spans = generate(m, checked)
        path = cache_dir() / f"endo_{key}.py"
        hit = path.is_file() and path.read_text(encoding="utf-8") == source
        if not hit:
            tmp = path.with_suffix(f".tmp{os.getpid()}_{threading.get_ident()}")
            tmp.write_text(source, encoding="utf-8")
            os.replace(tmp, path)
        name = f"endocrine_kernel_{key}"      # sim.runner imports the kernel by this name
        mod = sys.modules.get(name)
        if mod is None:
            spec = importlib.util.spec_from_file_location(name, path)
            mod = importlib.util.module_from_spec(spec)
            sys.modules[name] = mod
            spec.loader.exec_module(mod)
        return mod, source, spans, hit


def controller(m: ir.Model, params=None, checked: bool = False, families=None):
    from ..runtime import Controller
    mod, source, spans, _ = numba_module(m, checked)
    ctl = Controller(m, mod.step, "numba", params, checked=checked, source=source, spans=spans)
    ctl.module_path = mod.__file__
    return ctl


TARGET = Target("numba", "a Numba kernel module (Python source), compiled with numba.njit", controller,
                source=lambda m, checked=False: generate(m, checked)[0], output="dir", suffix="_kernel.py")
