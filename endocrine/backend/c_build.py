"""The C target (registered here: generation is :mod:`endocrine.backend.c`) as a kernel: the generated header, compiled with the system C compiler into a
shared library together with a small adapter that has the runtime's batch signature, called
through ctypes. This is what ``endocrine verify --target c`` runs against the reference.
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np

from endocrine.lang import ir
from endocrine.backend.c import CPrinter, error_sites, generate_c
from endocrine.backend.lowering import count_ops, lower
from endocrine.backend.names import cname
from endocrine.backend.registry import Target
from endocrine.backend.layout import KE, KERR, check_family_size, layout_of
from endocrine.backend.runtime import Controller

CFLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2"]


class NoCompiler(RuntimeError):
    pass


def c_compiler() -> str | None:
    return os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")


def adapter_source(m: ir.Model, header_name: str) -> str:
    """C that unpacks the struct-of-arrays batch into per-robot structs and back."""
    g = CPrinter(lower(m))
    L = layout_of(m)
    p = g.p
    fam_index = {f: k for k, f in enumerate(L.families)}
    lines = [f'#include "{header_name}"', "#include <stdlib.h>", "",
             "int endo_batch_step(int64_t n, int64_t tick, const double *P, double *F, int64_t *I, const double *X,",
             "                    double *O, const double *EP, double *EN, const int64_t *off, const int64_t *fam,",
             "                    const int64_t *mo, const int64_t *ms, const double *md, const double *mb, int64_t *err) {",
             "    (void)P; (void)F; (void)I; (void)X; (void)O; (void)EP; (void)EN; (void)off; (void)fam;",
             "    (void)ms; (void)md; (void)mb;",
             f"    {p}_params p;"]
    for k, q in enumerate(m.params):
        lines.append(f"    p.{cname(q.name)} = P[{k}];")
    for k in range(len(L.consts)):
        lines.append(f"    p.c{k} = P[{len(m.params) + k}];")
    for f, k in fam_index.items():
        lines.append(f"    if (fam[{k}] != {g.K(f)}) {{ err[{KE['kind']}] = {KERR['families']}; "
                     f"err[{KE['value']}] = fam[{k}]; return 0; }}")
    lines += ["    int64_t most = 0;", "    for (int64_t r = 0; r < n; ++r) if (mo[r + 1] - mo[r] > most) most = mo[r + 1] - mo[r];",
              f"    {p}_received *buf = ({p}_received *)malloc((size_t)(most > 0 ? most : 1) * sizeof({p}_received));",
              f"    if (!buf) {{ err[{KE['kind']}] = {KERR['memory']}; return 0; }}",
              "    for (int64_t r = 0; r < n; ++r) {",
              f"        {p}_state s; {p}_inputs in; {p}_outputs out; {p}_message em;",
              "        (void)in; (void)em;"]

    def loop(slot, body_fn, arr, family):
        j = slot.index
        if family:
            return [f"        for (int k = 0; k < {g.K(family)}; ++k) {body_fn(f'{arr}[(off[{j}] + k) * n + r]', '[k]')}"]
        return [f"        {body_fn(f'{arr}[off[{j}] * n + r]', '')}"]

    unpack, pack = [], []
    for s in L.F:
        name = {"hormone": cname(s.name), "memory": cname(s.name), "prevlet": "prev_" + s.name}[s.kind]
        cast = "(int32_t)" if s.dtype.startswith("index:") else ""
        unpack += loop(s, lambda a, k, name=name, cast=cast: f"s.{name}{k} = {cast}{a};", "F", s.family)
        pack += loop(s, lambda a, k, name=name: f"{a} = s.{name}{k};", "F", s.family)
    for s in L.I:
        if s.kind == "state":
            unpack.append(f"        s.state = (int32_t)I[off[{s.index}] * n + r];")
            pack.append(f"        I[off[{s.index}] * n + r] = s.state;")
        elif s.kind == "seed":
            unpack.append(f"        s.seed = (uint64_t)I[off[{s.index}] * n + r];")
        else:
            unpack.append(f"        s.{cname(s.name)} = (int32_t)I[off[{s.index}] * n + r];")
            pack.append(f"        I[off[{s.index}] * n + r] = s.{cname(s.name)};")
    for s in L.X:
        cast = "(int32_t)" if s.dtype.startswith("index:") or s.whole else ""
        unpack.append(f"        in.{cname(s.name)} = {cast}X[{s.index} * n + r];")
    lines += unpack
    lines += ["        int64_t cnt = 0;", "        for (int64_t e = mo[r]; e < mo[r + 1]; ++e) {",
              "            int64_t src = ms[e];"]
    for s in L.E:
        f = s.family
        if f:
            lines.append(f"            for (int k = 0; k < {g.K(f)}; ++k) buf[cnt].fields.{cname(s.name)}[k] = EP[(off[{s.index}] + k) * n + src];")
        else:
            lines.append(f"            buf[cnt].fields.{cname(s.name)} = EP[off[{s.index}] * n + src];")
    lines += ["            buf[cnt].distance = md[e];", "            buf[cnt].bearing = mb[e];", "            cnt += 1;",
              "            (void)src;", "        }",
              f"        int line = {p}_step(&s, &p, &in, buf, (size_t)cnt, tick, &out, &em);",
              f"        if (line != 0) {{ err[{KE['robot']}] = r; err[{KE['tick']}] = tick; err[{KE['value']}] = line; "
              f"err[{KE['kind']}] = {KERR['division']}; free(buf); return line; }}"]
    lines += pack
    for s in L.O:
        lines.append(f"        O[{s.index} * n + r] = (double)out.{cname(s.name)};")
    for s in L.E:
        if s.family:
            lines.append(f"        for (int k = 0; k < {g.K(s.family)}; ++k) EN[(off[{s.index}] + k) * n + r] = em.{cname(s.name)}[k];")
        else:
            lines.append(f"        EN[off[{s.index}] * n + r] = em.{cname(s.name)};")
    lines += ["    }", "    free(buf);", "    return 0;", "}", ""]
    return "\n".join(lines)


def build(m: ir.Model, families: dict[str, int], cache: Path | None = None) -> tuple[Path, str]:
    """Compile the header and the adapter into a shared library; (path, header source)."""
    from endocrine.backend.cache import cache_dir
    cc = c_compiler()
    if cc is None:
        raise NoCompiler("no C compiler found (set CC, or install gcc or clang)")
    header, _ = generate_c(m)
    g = CPrinter(lower(m))
    defines = [f"-D{g.K(f.name)}={families[f.name]}" for f in m.families if f.members is None]
    key = hashlib.sha256((header + repr(defines) + cc).encode()).hexdigest()[:20]
    d = (cache or cache_dir()) / f"c_{key}"
    lib = d / "libmodel.so"
    if not lib.is_file():
        d.mkdir(parents=True, exist_ok=True)
        hname = f"{g.p}.h"
        (d / hname).write_text(header)
        (d / "adapter.c").write_text(adapter_source(m, hname))
        cmd = [cc, *CFLAGS, "-shared", "-fPIC", *defines, "-o", str(lib) + ".tmp", str(d / "adapter.c"), "-lm"]
        res = subprocess.run(cmd, capture_output=True, text=True)
        if res.returncode != 0:
            raise RuntimeError(f"the C compiler refused the generated code ({' '.join(cmd)}):\n{res.stderr}")
        os.replace(str(lib) + ".tmp", lib)
    return lib, header


def c_controller(m: ir.Model, families: dict[str, int] | None = None, params=None) -> Controller:
    sizes = family_sizes(m, families)
    lib_path, header = build(m, sizes)
    lib = ctypes.CDLL(str(lib_path))
    fn = lib.endo_batch_step
    dp = ctypes.POINTER(ctypes.c_double)
    ip = ctypes.POINTER(ctypes.c_int64)
    fn.argtypes = [ctypes.c_int64, ctypes.c_int64, dp, dp, ip, dp, dp, dp, dp, ip, ip, ip, ip, dp, dp, ip]
    fn.restype = ctypes.c_int

    def ptr(a, t):
        assert a.flags["C_CONTIGUOUS"]
        return a.ctypes.data_as(t)

    sites = error_sites(m)

    def kernel(n, tick, P, F, I, X, O, EP, EN, off, fam, mo, ms, md, mb, err):
        args = [n, tick, ptr(np.ascontiguousarray(P), dp), ptr(F, dp), ptr(I, ip), ptr(np.ascontiguousarray(X), dp),
                ptr(O, dp), ptr(np.ascontiguousarray(EP), dp), ptr(EN, dp), ptr(np.ascontiguousarray(off), ip),
                ptr(np.ascontiguousarray(fam), ip), ptr(np.ascontiguousarray(mo), ip), ptr(np.ascontiguousarray(ms), ip),
                ptr(np.ascontiguousarray(md), dp), ptr(np.ascontiguousarray(mb), dp), ptr(err, ip)]
        fn(*args)
        if err[KE["kind"]] == KERR["division"]:
            sp = sites[int(err[KE["value"]]) - 1]
            raise ZeroDivisionError(f"{sp.file}:{sp.line}:{sp.col}: division by zero")
        if err[KE["kind"]] == KERR["families"]:
            raise ValueError(f"the C kernel was compiled for other family sizes ({sizes}); got {list(fam)}")
        if err[KE["kind"]] == KERR["memory"]:
            raise MemoryError("the C adapter could not allocate its message buffer")

    ctl = Controller(m, kernel, "c", params)
    ctl.source = header
    ctl.library = lib_path
    return ctl




def family_sizes(m: ir.Model, families: dict[str, int] | None = None) -> dict[str, int]:
    """The size of every family: declared, given, or the default 3; a size above the host
    profile's maximum (or below 1) is refused (ValueError)."""
    families = dict(families or {})
    unknown = [k for k in families if k not in {f.name for f in m.families}]
    if unknown:
        raise ValueError(f"model '{m.name}' has no family '{unknown[0]}'")
    sizes = {}
    for f in m.families:
        if f.members is not None:
            if f.name in families and families[f.name] != len(f.members):
                raise ValueError(f"family '{f.name}' has {len(f.members)} members declared in the model")
            sizes[f.name] = len(f.members)
        else:
            sizes[f.name] = check_family_size(m, f.name, families.get(f.name, 3))
    return sizes


def _struct(fields) -> tuple[int, int]:
    """(sizeof, alignment) of a C struct of (size, alignment, count) fields, in order."""
    off, align = 0, 1
    for size, al, count in fields:
        off = (off + al - 1) // al * al + size * count
        align = max(align, al)
    off = max(off, 1)
    return (off + align - 1) // align * align, align


def resource_report(m: ir.Model, families: dict[str, int] | None = None) -> dict:
    """Bytes of state per robot, bytes per message, arithmetic operations per tick, for the
    C target (``sizeof`` of its structs, with C's alignment) and the Numba target (rows of
    float64/int64). Operations count a loop over a family once per member."""
    L = layout_of(m)
    sizes = family_sizes(m, families)
    k = lambda s: sizes[s.family] if s.family else 1
    num = lambda t: (4, 4) if t.startswith("index:") else (8, 8)
    char = [(1, 1, 1)]
    state = [(8, 8, k(s)) for s in L.F if s.kind == "hormone"]
    state += [(*num(mm.type), 1) for mm in m.memories]
    state += [(*num(s.dtype), k(s)) for s in L.F if s.kind == "prevlet"]
    state += [(4, 4, 1), (8, 8, 1)]
    message = _struct([(8, 8, k(s)) for s in L.E] or char)
    received = _struct([(message[0], message[1], 1), (8, 8, 1), (8, 8, 1)])
    inputs = _struct([((4, 4) if s.whole else num(s.dtype)) + (1,) for s in L.X] or char)
    params = _struct([(8, 8, len(L.params) + len(L.consts))] if (L.params or L.consts) else char)
    ops = count_ops(lower(m), sizes)
    return {
        "model": m.name, "families": sizes,
        "c": {"state_bytes_per_robot": _struct(state)[0], "message_bytes": message[0],
              "received_entry_bytes": received[0], "inputs_bytes": inputs[0], "params_bytes": params[0],
              "ops_per_tick": ops["per_tick"], "ops_per_received_message": ops["per_message"]},
        "numba": {"state_bytes_per_robot": 8 * (sum(k(s) for s in L.F) + len(L.I)),
                  "message_bytes": 8 * sum(k(s) for s in L.E), "inputs_bytes": 8 * len(L.X)},
    }


def format_report(r: dict) -> str:
    c, n = r["c"], r["numba"]
    fam = ", ".join(f"{k}={v}" for k, v in r["families"].items())
    return "\n".join([
        f"resources of {r['model']}" + (f" (families: {fam})" if fam else ""),
        f"  C:     {c['state_bytes_per_robot']} bytes of state per robot, {c['message_bytes']} bytes per message "
        f"({c['received_entry_bytes']} per received entry), {c['inputs_bytes']} bytes of inputs",
        f"         about {c['ops_per_tick']} arithmetic operations per tick, plus {c['ops_per_received_message']} per received message",
        f"  Numba: {n['state_bytes_per_robot']} bytes of state per robot, {n['message_bytes']} bytes per message, "
        f"{n['inputs_bytes']} bytes of inputs (float64/int64 rows)",
        "  (operations: arithmetic, comparisons and calls in the generated step; a loop over a family counts once per member)"])


def controller(m: ir.Model, params=None, checked: bool = False, families=None):
    return c_controller(m, families, params)


def _missing():
    return None if c_compiler() else "no C compiler found (set CC, or install gcc or clang)"


TARGET = Target("c", "one dependency-free C99 header", controller, source=lambda m, checked=False: generate_c(m)[0],
                output="file", suffix=".h", missing=_missing)
