"""Fuzz campaign: hostile inputs to the front end, the later stages and the command line.

    python benchmarks/fuzz.py [--inputs 100000] [--seed 0] [--out benchmarks/fuzz-result.json]

Three kinds of input, drawn with Hypothesis (its strategies and its search; a failing input
is recorded, not shrunk, and the campaign goes on):

* ``grammar``: models generated from the grammar's productions (every declaration, clause
  and expression form, names that collide with keywords, Python and C, numbers at the
  edges of float64, nesting around and far beyond the limit, hostile import paths);
* ``mutant``: the bundled models (``models/``) and the valid fixtures, mutated: lines
  deleted, duplicated and swapped, tokens inserted, numbers replaced by extreme ones,
  expressions wrapped hundreds deep, bytes flipped (invalid UTF-8, NUL), text truncated;
  checked with their imports resolving from the model's own folder;
* ``cli``: command lines of every command with hostile options and paths (missing folders,
  folders, the command's own inputs, /proc/self/mem, 300-character names, negative and
  huge numbers, files that are not models, databases or experiments), run in-process.

The oracle, for every input: no exception escapes; every diagnostic has a catalogued code and
a position and renders; a model that checks round-trips through its IR's JSON, its generated
Python compiles, its C header generates, and the reference interpreter runs it a few ticks
(a run-time NaN or division by zero is an expected error, anything else is a failure). A
command exits 0, 1 or 2 with no traceback and leaves its input files unchanged.

Results (counts, failures with their input) go to ``--out``; docs/fuzzing.md has the figures.

Past the front end (issue 22), ``--format scenario`` and ``--format experiment`` feed hostile
scenario and experiment TOML files to ``endocrine run MODEL --scenario FILE`` and to
``endocrine experiment FILE`` (then ``stats`` and ``export`` of what it stored); each case runs
in a worker process under an RLIMIT_CPU the kernel enforces (``--cpu-limit``, 20 s) and a
wall-clock guard, and the oracle counts tracebacks, hangs and refusals that name no file::

    python benchmarks/fuzz.py --format scenario --inputs 10000 --seed 22
    python benchmarks/fuzz.py --format experiment --inputs 10000 --seed 22
"""
from __future__ import annotations

import argparse
import copy
import hashlib
import json
import os
import platform
import shutil
import sys
import tempfile
import time
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from hypothesis import HealthCheck, Phase, given, settings, seed as hseed, strategies as st  # noqa: E402

from endocrine.lang import ir  # noqa: E402
from endocrine.lang.diagnostics import CATALOG, render  # noqa: E402
from endocrine.lang.frontend import check_bytes  # noqa: E402
from endocrine.lang.parse import MAX_DEPTH  # noqa: E402

# ---- the grammar, as generators ---------------------------------------------------------
KEYWORDS = ["model", "host", "import", "family", "param", "input", "hormone", "let", "memory", "emit",
            "output", "states", "initial", "override", "base", "decay", "init", "stimulus", "inhibitor",
            "when", "unless", "every", "on", "enter", "if", "then", "else", "and", "or", "not", "for", "in",
            "where", "from", "true", "false", "tick", "over", "s", "ticks"]
HOSTS = ["foraging", "foraging_areas", "mapping", "forage", "h" * 300, "__init__", "profiles"]
INPUTS = ["avoiding", "delivered", "at_nest", "holding", "item_visible", "picked_up", "collision", "demand",
          "speed_now", "wall_distance", "left", "right", "in_area", "area_visible"]
NAMES = INPUTS + ["h", "hunger", "sleep", "x", "y", "k", "p", "q", "gamma", "m", "a", "area", "received",
                  "speed", "search", "rest", "retreat", "lambda", "class", "def", "return", "int", "double",
                  "__class__", "_", "main", "static", "self", "np", "numba", "exec", "x" * 300]
BEHAVIOURS = ["random_walk", "go_home", "idle", "wall_follow", "forage", "go_to_area", "dance"]
NUMBERS = ["0", "1", "2", "0.5", "0.999", "1.0", "250", "1e999", "1e308", "1e-320", "5e-3", "00", "0.0",
           "99999999999999999999999", "1.7976931348623157e308", "4.9e-324", "3", "100", "0.001"]
FUNCS = ["min", "max", "clamp", "abs", "sign", "exp", "log", "sqrt", "floor", "relevance", "weight_for",
         "base_for", "prev", "in_state", "random", "random_index", "sum", "count", "any", "all", "argmax",
         "argmin", "foo", "eval"]
IMPORTS = ["/etc/passwd", "/proc/self/mem", "/dev/zero", "../ch5/hibas.endo", "sleep.endo", "speed.endo",
           "x.endo", "", ".", "..", "a" * 300 + ".endo", "/etc/passwd.endo", "modules/avoid.endo",
           "../../../../../../etc/passwd", "\\\\x.endo", "system1.endo", "nope/../sleep.endo"]

name = st.one_of(st.sampled_from(NAMES), st.sampled_from(KEYWORDS), st.from_regex(r"[A-Za-z_][A-Za-z0-9_]{0,10}",
                                                                                  fullmatch=True))
number = st.one_of(st.sampled_from(NUMBERS), st.integers(0, 10 ** 6).map(str),
                   st.floats(0, 1e6, allow_nan=False, allow_infinity=False).map(lambda f: f"{f:.6f}"))
atom = st.one_of(number, name, st.sampled_from(["true", "false", "m.distance", "m.bearing"]))


def _extend(inner):
    op = st.sampled_from(["+", "-", "*", "/", "**", "<", "<=", ">", ">=", "==", "!=", "and", "or"])
    return st.one_of(
        st.tuples(inner, op, inner).map(lambda t: f"{t[0]} {t[1]} {t[2]}"),
        inner.map(lambda e: f"({e})"),
        inner.map(lambda e: f"not {e}"),
        inner.map(lambda e: f"-{e}"),
        st.tuples(inner, inner, inner).map(lambda t: f"if {t[0]} then {t[1]} else {t[2]}"),
        st.tuples(st.sampled_from(FUNCS), st.lists(inner, max_size=3)).map(lambda t: f"{t[0]}({', '.join(t[1])})"),
        st.tuples(st.sampled_from(["sum", "max", "min", "any", "all", "argmax"]), inner, name, name,
                  st.none() | inner).map(
            lambda t: f"{t[0]}({t[1]} for {t[2]} in {t[3]}{' where ' + t[4] if t[4] else ''})"),
        st.tuples(inner, name).map(lambda t: f"count({t[1]} in received where {t[0]})"),
        st.tuples(name, inner).map(lambda t: f"{t[0]}[{t[1]}]"),
        st.tuples(st.sampled_from(["max", "min"]), inner, inner).map(
            lambda t: f"{t[0]}({t[1]} for m in received, default={t[2]})"),
        st.tuples(st.sampled_from(["relevance", "weight_for"]), inner, inner).map(
            lambda t: f"{t[0]}({t[1]}, sat={t[2]})"),
    )


expr = st.recursive(atom, _extend, max_leaves=24)


def _deep(kind_depth):
    kind, d = kind_depth
    return {"if": "if avoiding then " * d + "1" + " else 0" * d, "not": "not " * d + "avoiding",
            "neg": "-" * d + "1", "pow": "2 ** " * d + "1", "sum": " + ".join(["1"] * (d + 1)),
            "paren": "(" * d + "1" + ")" * d, "call": "abs(" * d + "1" + ")" * d,
            "index": "h[" * d + "a" + "]" * d}[kind]


deep_expr = st.tuples(st.sampled_from(["if", "not", "neg", "pow", "sum", "paren", "call", "index"]),
                      st.sampled_from([MAX_DEPTH - 1, MAX_DEPTH, MAX_DEPTH + 1, 200, 500, 1500])).map(_deep)
any_expr = st.one_of(expr, expr, expr, deep_expr)
ov = st.sampled_from(["", "", "", "override "])
rng = st.one_of(st.none(), st.tuples(st.one_of(number, st.just("-1"), name), st.one_of(number, name)).map(
    lambda t: f" in {t[0]}..{t[1]}"))
doc = st.one_of(st.none(), st.sampled_from(['"a doc"', '"\\"quoted\\" \\n"', '"' + "d" * 500 + '"']))


def _opt(x):
    return x or ""


UNITS = st.one_of(st.sampled_from(["s", "ticks", "ms", "min", "S", "tick"]), name)
clause = st.one_of(
    st.tuples(st.sampled_from(["base", "decay", "init"]), any_expr).map(lambda t: f"{t[0]} {t[1]}"),
    st.tuples(any_expr, UNITS).map(lambda t: f"decay over {t[0]} {t[1]}"),
    st.tuples(st.sampled_from(["stimulus", "inhibitor"]), any_expr,
              st.one_of(st.none(), st.tuples(st.sampled_from(["when", "unless"]), expr))).map(
        lambda t: f"{t[0]} {t[1]}" + (f" {t[2][0]} {t[2][1]}" if t[2] else "")))
family_index = st.one_of(st.none(), st.tuples(name, name).map(lambda t: f"[{t[0]} in {t[1]}]"))
declaration = st.one_of(
    st.sampled_from(IMPORTS).map(lambda p: f'import "{p}"'),
    st.tuples(st.one_of(number, st.sampled_from(["0", "0.1", "1e999", "4.9e-324", "0.0"])), UNITS).map(
        lambda t: f"tick {t[0]} {t[1]}"),
    st.tuples(name, doc, st.one_of(st.just("from host"), st.lists(name, min_size=1, max_size=4).map(
        lambda ns: "= {" + ", ".join(ns) + "}"))).map(lambda t: f"family {t[0]} {_opt(t[1])} {t[2]}"),
    st.tuples(ov, name, any_expr, rng, doc).map(lambda t: f"{t[0]}param {t[1]} = {t[2]}{_opt(t[3])} {_opt(t[4])}"),
    st.tuples(st.sampled_from(INPUTS) | name, st.sampled_from(["bool", "float", "int", "area", "str", "x" * 300]),
              rng).map(lambda t: f"input {t[0]}: {t[1]}{_opt(t[2])}"),
    st.tuples(ov, name, family_index, st.tuples(number, number), st.lists(clause, max_size=5)).map(
        lambda t: f"{t[0]}hormone {t[1]} {_opt(t[2])} in {t[3][0]}..{t[3][1]} {{ {' '.join(t[4])} }}"),
    st.tuples(ov, name, family_index, any_expr).map(lambda t: f"{t[0]}let {t[1]} {_opt(t[2])} = {t[3]}"),
    st.tuples(ov, name, st.sampled_from(["float", "bool", "int", "area"]), expr,
              st.lists(st.one_of(expr.map(lambda e: f"every: {e}"),
                                 st.tuples(name, expr).map(lambda t: f"on enter {t[0]}: {t[1]}"),
                                 st.tuples(expr, expr).map(lambda t: f"on {t[0]}: {t[1]}")), max_size=3)).map(
        lambda t: f"{t[0]}memory {t[1]}: {t[2]} = {t[3]}" + (f" {{ {' '.join(t[4])} }}" if t[4] else "")),
    st.tuples(ov, name, family_index, st.one_of(st.none(), expr)).map(
        lambda t: f"{t[0]}emit {t[1]} {_opt(t[2])}" + (f" = {t[3]}" if t[3] else "")),
    st.tuples(ov, st.sampled_from(["speed", "wheel", "left", "x"]), any_expr).map(lambda t: f"{t[0]}output {t[1]} = {t[2]}"),
    st.lists(st.tuples(name, st.sampled_from(BEHAVIOURS)), max_size=4).map(
        lambda ss: "states { " + ", ".join(f"{a}: {b}" for a, b in ss) + " }"),
    name.map(lambda n: f"initial {n}"),
    st.tuples(ov, name, name, expr).map(lambda t: f"{t[0]}{t[1]} -> {t[2]} when {t[3]}"),
    st.tuples(name, st.lists(st.tuples(name, expr), max_size=3)).map(
        lambda t: f"on enter {t[0]} {{ " + " ".join(f"{a} = {b}" for a, b in t[1]) + " }"),
)
grammar_model = st.tuples(
    name, doc, st.one_of(st.sampled_from(HOSTS), name),
    st.lists(declaration, max_size=14),
    st.sampled_from(["\n", " ", "\n\n", "\r\n", "\t"]),
).map(lambda t: (f"model {t[0]} {_opt(t[1])} host {t[2]}{t[4]}" + t[4].join(t[3]) + "\n").encode("utf-8"))

# ---- mutators over the bundled models ---------------------------------------------------
SEEDS = sorted((ROOT / "models").rglob("*.endo")) + sorted((ROOT / "tests/fixtures/check/valid").rglob("*.endo"))
SEED_TEXT = [(p, p.read_bytes()) for p in SEEDS]
INSERTS = [b"(", b")", b"{", b"}", b"not ", b"-", b"**", b" 1e999 ", b"\x00", b"\xff", b"\xc3", b"'", b"@",
           b"\xe2\x98\x83", b"\r", b"override ", b"param p = p\n", b'import "/etc/passwd"\n', b"#", b"\"",
           b"let x = sqrt(0 - 1)\n", b"when ", b"->", b"..", b" in ", b"m.", b"received", b"prev(", b"[a]",
           b"tick 0.1 s\n", b"tick 0 s\n", b" over ", b" s ", b" ticks "]


def mutate(data: bytes, ops) -> bytes:
    for op, a, b in ops:
        n = len(data)
        i = a % (n + 1)
        if op == "delete":
            data = data[:i] + data[i + b % 40:]
        elif op == "insert":
            data = data[:i] + INSERTS[b % len(INSERTS)] + data[i:]
        elif op == "flip" and n:
            data = data[:i % n] + bytes([data[i % n] ^ (1 << (b % 8))]) + data[i % n + 1:]
        elif op == "truncate":
            data = data[:i]
        elif op in ("dup_line", "del_line", "swap_lines"):
            lines = data.split(b"\n")
            j, k = a % len(lines), b % len(lines)
            if op == "dup_line":
                lines.insert(j, lines[k])
            elif op == "del_line":
                del lines[j]
            else:
                lines[j], lines[k] = lines[k], lines[j]
            data = b"\n".join(lines)
        elif op == "number":
            digits = [k for k, c in enumerate(data) if 48 <= c <= 57]
            if digits:
                k = digits[a % len(digits)]
                data = data[:k] + NUMBERS[b % len(NUMBERS)].encode() + data[k + 1:]
        elif op == "wrap":
            # wrap the text after a '=' or a clause keyword in many levels of one construct
            eq = [k for k, c in enumerate(data) if c == ord("=")]
            if eq:
                k = eq[a % len(eq)] + 1
                depth = [5, MAX_DEPTH, 300, 1200][b % 4]
                pre, post = [(b"(", b")"), (b"not (", b")"), (b"-(", b")"), (b"abs(", b")"),
                             (b"2 ** (", b")"), (b"if true then (", b") else 0")][(b // 4) % 6]
                end = data.find(b"\n", k)
                end = len(data) if end < 0 else end
                data = data[:k] + pre * depth + data[k:end] + post * depth + data[end:]
    return data


MUTATIONS = ["delete", "insert", "flip", "truncate", "dup_line", "del_line", "swap_lines", "number", "wrap"]
mutant = st.tuples(st.sampled_from(range(len(SEED_TEXT))),
                   st.lists(st.tuples(st.sampled_from(MUTATIONS), st.integers(0, 2 ** 31), st.integers(0, 2 ** 31)),
                            min_size=1, max_size=5))

# ---- the oracle for one model -------------------------------------------------------------
RUNTIME_OK = ("KernelError", "ZeroDivisionError", "FloatingPointError")


class Campaign:
    def __init__(self, out_dir: Path):
        self.counts = {"grammar": 0, "mutant": 0, "cli": 0}
        self.outcomes: dict[str, int] = {}
        self.failures: list[dict] = []
        self.failure_kinds: dict[str, int] = {}
        self.tmp = out_dir

    def note(self, outcome: str):
        self.outcomes[outcome] = self.outcomes.get(outcome, 0) + 1

    def fail(self, kind: str, what: str, data, exc: BaseException | None = None):
        tb = traceback.format_exception(exc) if exc is not None else []
        where = next((l.strip() for l in reversed(tb) if l.strip().startswith("File")), "")
        key = f"{kind}: {what}: {type(exc).__name__ if exc else ''} {where}"[:300]
        self.failure_kinds[key] = self.failure_kinds.get(key, 0) + 1
        if self.failure_kinds[key] <= 2 and len(self.failures) < 60:
            shown = data if isinstance(data, (list, str)) else data.decode("utf-8", "backslashreplace")
            self.failures.append({"kind": kind, "what": what, "input": shown if isinstance(shown, list) else shown[:3000],
                                  "error": "".join(tb[-6:])[-3000:]})

    def model(self, kind: str, data: bytes, base_dir: Path):
        self.counts[kind] += 1
        try:
            res = check_bytes(data, "fuzz.endo", base_dir)
        except BaseException as e:      # noqa: BLE001 - the point is to catch anything
            if isinstance(e, KeyboardInterrupt):
                raise
            return self.fail(kind, "check raised", data, e)
        try:
            for d in res.diagnostics:
                if d.code not in CATALOG or d.code == "E999":
                    return self.fail(kind, f"diagnostic {d.code}", data)
                if d.span is None:
                    return self.fail(kind, f"diagnostic {d.code} without a position", data)
                render(d, res.sources)
                json.dumps(d.to_json())
        except BaseException as e:       # noqa: BLE001
            return self.fail(kind, "rendering a diagnostic raised", data, e)
        if not res.ok:
            self.note("refused with diagnostics")
            return
        self.note("checked")
        m = res.model
        try:
            if ir.Model.model_validate_json(m.model_dump_json()) != m:
                return self.fail(kind, "IR JSON round trip differs", data)
        except BaseException as e:       # noqa: BLE001
            return self.fail(kind, "IR JSON round trip raised", data, e)
        try:
            from endocrine.backend.numba import generate
            source, _ = generate(m)
            compile(source, "kernel", "exec")
        except BaseException as e:       # noqa: BLE001
            return self.fail(kind, "Python code generation raised", data, e)
        try:
            from endocrine.backend.c import generate_c
            generate_c(m)
        except BaseException as e:       # noqa: BLE001
            return self.fail(kind, "C code generation raised", data, e)
        try:
            from endocrine.backend.verify import verify
            verify(m, "reference", robots=2, ticks=3, seed=self.counts[kind])
            self.note("ran")
        except BaseException as e:       # noqa: BLE001
            if type(e).__name__ in RUNTIME_OK:
                self.note("run-time error with its location")
            else:
                return self.fail(kind, "reference run raised", data, e)

    # ---- the command line ----
    def cli(self, argv: list[str], world: list[Path]):
        from click.testing import CliRunner
        from endocrine.lab.cli import main
        self.counts["cli"] += 1
        # the command's inputs: the world's files it names other than as an output (and the
        # module that uses.endo imports)
        named = {a for k, a in enumerate(argv) if k == 0 or argv[k - 1] not in ("-o", "--out", "--trace", "--render")}
        inputs = [p for p in world if str(p) in named]
        if any(p.name == "uses.endo" for p in inputs):
            inputs += [p for p in world if p.name == "speed.endo"]
        before = {p: _digest(p) for p in inputs}
        try:
            res = CliRunner().invoke(main, argv, catch_exceptions=True)
        except BaseException as e:       # noqa: BLE001
            return self.fail("cli", "invoke raised", argv, e)
        exc = res.exception
        if exc is not None and not isinstance(exc, SystemExit):
            return self.fail("cli", f"exit {res.exit_code} with an exception", argv,
                             exc.with_traceback(res.exc_info[2]) if res.exc_info else exc)
        if res.exit_code not in (0, 1, 2):
            return self.fail("cli", f"exit status {res.exit_code}", argv)
        if "Traceback" in res.output or "Traceback" in (res.stderr or ""):
            return self.fail("cli", "traceback in the output", argv)
        changed = [str(p) for p in inputs if _digest(p) != before[p]]
        if changed:
            return self.fail("cli", f"an input changed: {changed}", argv)
        self.note(f"cli exit {res.exit_code}")


def _digest(p: Path) -> str | None:
    try:
        return hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else None
    except OSError:
        return None


# ---- command lines ----------------------------------------------------------------------
def cli_world(tmp: Path) -> dict:
    """Files a hostile command line points at (made once per campaign, checked never to change)."""
    w = tmp / "world"
    if w.exists():
        shutil.rmtree(w)
    (w / "mods").mkdir(parents=True)
    shutil.copy(ROOT / "models/ch4/sleep.endo", w / "sleep.endo")
    shutil.copy(ROOT / "models/ch6/speed.endo", w / "mods/speed.endo")
    (w / "uses.endo").write_text('model uses host foraging\nimport "mods/speed.endo"\n')
    (w / "junk.txt").write_bytes(b"root:x:0:0:root:/root:/bin/bash\n\x00\xff")
    (w / "empty.sqlite").write_bytes(b"")
    (w / "text.sqlite").write_text("not a database\n" * 20)
    (w / "trace.csv").write_text("tick,robot,x\n0,0,abc\n")
    (w / "exp.toml").write_text(f'name = "f"\nreplicates = 1\n[[conditions]]\nname = "c"\nmodel = "sleep.endo"\n'
                                f'scenario = "ch4/octagon"\nrobots = [0]\nticks = 5\n')
    (w / "bad.toml").write_text("name = \n[[[")
    (w / "params.toml").write_text("[params]\ngamma_A = 'x'\n")
    return {"dir": w, "inputs": [w / n for n in ("sleep.endo", "mods/speed.endo", "uses.endo", "junk.txt",
                                                   "empty.sqlite", "text.sqlite", "trace.csv", "exp.toml",
                                                   "bad.toml", "params.toml")]}


def cli_argv(w: Path):
    models = [str(w / "sleep.endo"), str(w / "uses.endo"), str(w / "junk.txt"), str(w), "/proc/self/mem",
              str(w / "none.endo"), "a" * 300 + ".endo", ""]
    outs = [str(w / "o" / "x.out"), str(w), str(w / "sleep.endo"), str(w / "mods/speed.endo"), "/proc/self/mem",
            str(w / ("y" * 300 + ".h")), str(w / "tmp-out.json"), "", str(w / "junk.txt")]
    nums = ["-1", "0", "1", "3", "1e309", "nan", "abc", "99999999999999999999999", "-0", "2"]
    dbs = [str(w / "empty.sqlite"), str(w / "text.sqlite"), str(w / "sleep.endo"), str(w / "none.sqlite"), str(w)]
    model = st.sampled_from(models)
    out = st.sampled_from(outs)
    num = st.sampled_from(nums)
    return st.one_of(
        st.tuples(model, st.sampled_from([[], ["--format", "json"], ["--explain"], ["--path", str(w / "mods")],
                                          ["--path", "/nonexistent"]])).map(lambda t: ["check", t[0], *t[1]]),
        st.tuples(model, out, st.sampled_from([[], ["--format", "dot"], ["--format", "svg"], ["--format", "json"],
                                               ["--params"]])).map(lambda t: ["graph", t[0], "-o", t[1], *t[2]]),
        st.tuples(model, out, st.sampled_from(["ir", "c", "numba"]), st.sampled_from([[], ["--report"]])).map(
            lambda t: ["compile", t[0], "--target", t[2], "-o", t[1], *t[3]]),
        out.map(lambda o: ["schema", "-o", o]),
        st.tuples(st.sampled_from(dbs), st.sampled_from([[], ["--consistency"], ["--metric", "x"], ["--json"]])).map(
            lambda t: ["stats", t[0], *t[1]]),
        st.tuples(st.sampled_from(dbs), out).map(lambda t: ["plot", t[0], "-o", t[1]]),
        st.tuples(st.sampled_from([str(w / "trace.csv"), str(w / "junk.txt"), str(w / "none.csv")]), out).map(
            lambda t: ["plot-trace", t[0], "-o", t[1]]),
        st.tuples(st.sampled_from([str(w / "exp.toml"), str(w / "bad.toml"), str(w / "junk.txt")]), out).map(
            lambda t: ["experiment", t[0], "--out", t[1]]),
        st.tuples(st.sampled_from([str(w / "sleep.endo"), str(w / "junk.txt"), str(w / "none.endo")]),
                  st.sampled_from(["ch4/octagon", "nope", str(w / "bad.toml"), str(w / "junk.txt")]),
                  st.sampled_from(["--seed", "--robots", "--ticks", "--trials", "--workers"]), num,
                  st.sampled_from([[], ["--trace", "{out}"], ["--render", "{out}"], ["--param", "gamma_A=abc"],
                                   ["--param", "nope=1"], ["--params-file", str(w / "params.toml")],
                                   ["--trace-robots", "0,99"], ["--json"]]), out).map(
            lambda t: ["run", t[0], "--scenario", t[1], "--ticks", "20", "--robots", "3", t[2], t[3],
                       *[x.replace("{out}", t[5]) for x in t[4]]]),
        st.tuples(st.sampled_from([str(w / "sleep.endo"), str(w / "junk.txt")]),
                  st.sampled_from(["--seed", "--robots", "--ticks"]), num,
                  st.sampled_from([[], ["--family", "area=0"], ["--family", "x"], ["--target", "reference"]])).map(
            lambda t: ["verify", t[0], "--ticks", "5", "--robots", "2", t[1], t[2], *t[3]]),
        # tune only with a bad number: a valid one runs a genetic algorithm of simulations
        st.tuples(st.sampled_from(["--param", "--population", "--generations", "--seed"]),
                  st.sampled_from(["-1", "nan", "abc", "1e309", "99999999999999999999999"])).map(
            lambda t: ["tune", str(w / "sleep.endo"), "--scenario", "ch4/octagon", "--param", "gamma_A=0..1",
                       "--population", "2", "--generations", "0", "--trials", "1", "--ticks", "10", "--robots",
                       "2", t[0], t[1]]),
    )


# ---- driving Hypothesis ------------------------------------------------------------------
def run(n_inputs: int, seed: int, out: Path, progress_every: int = 2000, share: dict | None = None,
        max_seconds: float | None = None, light_cli: bool = False) -> dict:
    """The campaign; ``light_cli`` leaves out the command lines that compile and simulate
    (run, verify, tune), for the sample in the test suite."""
    tmp = Path(tempfile.mkdtemp(prefix="endocrine-fuzz-"))
    os.environ.setdefault("ENDOCRINE_CACHE_DIR", str(tmp / "cache"))
    camp = Campaign(tmp)
    world = cli_world(tmp)
    share = share or {"grammar": 0.485, "mutant": 0.485, "cli": 0.03}
    target = {k: int(n_inputs * v) for k, v in share.items()}
    target["grammar"] += n_inputs - sum(target.values())
    t0 = time.perf_counter()
    last = [0]

    def report(force=False):
        total = sum(camp.counts.values())
        if force or total - last[0] >= progress_every:
            last[0] = total
            rate = total / max(1e-9, time.perf_counter() - t0)
            print(f"{total:>7} inputs  {camp.counts}  failures {sum(camp.failure_kinds.values())}  "
                  f"{rate:.0f}/s", flush=True)
            _write(out, camp, n_inputs, seed, time.perf_counter() - t0, done=False)

    chunk = 500
    cfg = dict(deadline=None, database=None, phases=[Phase.generate],
               suppress_health_check=list(HealthCheck))

    def left(kind):       # a chunk never runs past the kind's share
        return max(1, min(chunk, target[kind] - camp.counts[kind]))

    def grammar_chunk(k):
        @hseed(seed * 1_000_003 + k)
        @settings(max_examples=left("grammar"), **cfg)
        @given(grammar_model)
        def body(data):
            camp.model("grammar", data, ROOT / "models" / "ch6")
            report()
        body()

    def mutant_chunk(k):
        @hseed(seed * 1_000_033 + k)
        @settings(max_examples=left("mutant"), **cfg)
        @given(mutant)
        def body(m):
            idx, ops = m
            path, data = SEED_TEXT[idx]
            camp.model("mutant", mutate(data, ops), path.parent)
            report()
        body()

    argv = cli_argv(world["dir"])
    if light_cli:
        argv = argv.filter(lambda a: a[0] not in ("run", "verify", "tune") and "numba" not in a)

    def cli_chunk(k):
        @hseed(seed * 1_000_037 + k)
        @settings(max_examples=min(left("cli"), 200), **cfg)
        @given(argv)
        def body(a):
            camp.cli(a, world["inputs"])
            for leftover in world["dir"].glob("tmp-out*"):
                shutil.rmtree(leftover) if leftover.is_dir() else leftover.unlink()
            report()
        body()

    k = 0
    runners = {"grammar": grammar_chunk, "mutant": mutant_chunk, "cli": cli_chunk}
    while any(camp.counts[kind] < target[kind] for kind in target):
        if max_seconds is not None and time.perf_counter() - t0 > max_seconds:
            print(f"stopping: the time limit of {max_seconds:.0f} s is reached", flush=True)
            break
        for kind, fn in runners.items():
            if camp.counts[kind] < target[kind]:
                fn(k)
        k += 1
    report(force=True)
    result = _write(out, camp, n_inputs, seed, time.perf_counter() - t0, done=True)
    shutil.rmtree(tmp, ignore_errors=True)
    return result


def _write(out: Path, camp: Campaign, n_inputs: int, seed: int, seconds: float, done: bool) -> dict:
    import hypothesis
    result = {
        "done": done, "requested": n_inputs, "inputs": sum(camp.counts.values()), "by_kind": camp.counts,
        "outcomes": dict(sorted(camp.outcomes.items())), "failures": sum(camp.failure_kinds.values()),
        "failure_kinds": camp.failure_kinds, "examples": camp.failures, "seed": seed,
        "seconds": round(seconds, 1), "hypothesis": hypothesis.__version__,
        "python": platform.python_version(), "machine": f"{platform.machine()}, {os.cpu_count()} cores",
        "max_depth": MAX_DEPTH,
    }
    out.write_text(json.dumps(result, indent=2) + "\n")
    return result


# ---- past the front end: scenario and experiment files ------------------------------------
# Each case is a TOML document built from a shipped scenario or a small valid experiment by
# structured mutations (a key set to a hostile value, removed, or added; generated polygons,
# walls, events, item groups, sweep ranges; then, for some, the text itself damaged). Every case
# runs in a worker process forked from the warmed-up campaign process, under an RLIMIT_CPU the
# worker sets before each case (the kernel stops it with SIGXCPU) and a wall-clock guard in the
# campaign process: a case that is killed is a hang, an exception or a traceback a failure.
#
# The values a valid case can take are small (swarms of a few robots, runs of a few ticks, a few
# replicates), so that every case the tools accept finishes well under the CPU limit; the
# hostile values lie outside what is accepted (NaN, infinities, 1e21, 2^63, negative, empty,
# lists of 2,000 points, 10,001 events, ...), so what they test is the refusal.
import contextlib  # noqa: E402
import math  # noqa: E402
import select  # noqa: E402
import signal  # noqa: E402
import tomllib  # noqa: E402

HOSTILE_NUMBERS = [float("nan"), float("inf"), float("-inf"), 0, -1, -0.0, 1e21, 1e308, 5e-324, 2 ** 63, 2 ** 64,
                   -2 ** 63, 100_001, 50_000_000, 10_000_001, 1e-300, 0.5, 1, 2, 3, 10, 1.7976931348623157e308]
HOSTILE_STRINGS = ["", "x" * 2000, "\x00", "nest", "area", "default", "../../etc/passwd", "\u202e", "ch4/octagon",
                   "nope", "rect"]
SCENARIO_KEYS = [
    "ticks", "sample_every", "stop", "name", "doc", "boundary", "boundary.rect", "boundary.octagon", "boundary.polygon",
    "walls", "regions", "items", "items.count", "items.place", "items.groups", "items.per_region", "items.value",
    "items.respawn", "items.pickup_distance", "robots", "robots.count", "robots.start", "robots.radius", "robots.speed",
    "robots.turn_rate", "robots.axle", "robots.types", "robots.wear_zeta", "sensors.avoid_range",
    "sensors.contact_range", "sensors.avoid_cone", "sensors.camera", "sensors.rab", "sensors.proximity",
    "energy.model", "energy.forward", "energy.coefficients", "demand.target_items", "demand.allotted_s",
    "random_walk.turn_probability", "random_walk.max_turn", "avoidance.no_turn", "avoidance.soft_turn",
    "avoidance.hard_turn", "avoidance.delta", "avoidance.goal_weight", "nest.home_depth", "nest.rest_depth",
    "nest.settle_ticks", "events", "unknown_key", "robots.unknown"]


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if v != v else ("inf" if v == float("inf") else "-inf" if v == float("-inf") else repr(v))
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{json.dumps(str(k))} = {_toml_value(x)}" for k, x in v.items()) + " }"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return json.dumps(str(v))


def toml_text(doc: dict) -> str:
    """A TOML document of top-level keys with inline values (any nesting)."""
    return "".join(f"{json.dumps(str(k))} = {_toml_value(v)}\n" for k, v in doc.items())


hostile_number = st.sampled_from(HOSTILE_NUMBERS)
coordinate = st.one_of(st.sampled_from([0.0, 1.0, -1.0, 2.5, 4.0, -4.0, 8.0, float("nan"), float("inf"), 1e21,
                                        1e-300, 100_001.0]), st.floats(-10, 10, allow_nan=False))
point = st.lists(coordinate, min_size=2, max_size=2)
polygon = st.one_of(st.lists(point, min_size=0, max_size=12),
                    st.integers(3, 64).map(lambda n: [[4 * math.cos(2.399 * k), 4 * math.sin(2.399 * k)]
                                                      for k in range(n)]),
                    st.integers(3, 64).map(lambda n: [[4 * math.cos(2 * math.pi * k / n), 4 * math.sin(
                        2 * math.pi * k / n)] for k in range(n)]),
                    st.just([[0, 0]] * 3), st.just([[0.0, float(k % 2)] for k in range(2000)]),
                    st.just([[-4, -4], [4, 4], [4, -4], [-4, 4]]))
rect = st.one_of(st.lists(coordinate, min_size=4, max_size=4), st.lists(coordinate, min_size=0, max_size=6),
                 st.just([-1.0, -1.0, 1.0, 1.0]), st.just([10.0, 10.0, 12.0, 12.0]))
hostile = st.one_of(
    hostile_number, st.sampled_from(HOSTILE_STRINGS), st.booleans(), st.just([]), st.just({}), rect, polygon,
    st.lists(hostile_number, max_size=4),
    st.dictionaries(st.sampled_from(["count", "rect", "x", "name", "kind"]), hostile_number, max_size=3))
wall = st.fixed_dictionaries({"points": polygon}, optional={"name": st.sampled_from(["door", "", "w" * 300]),
                                                            "closed": st.booleans()})
event = st.fixed_dictionaries({"at": st.one_of(st.integers(0, 30), hostile_number)}, optional={
    "add_robots": st.one_of(st.integers(1, 5), hostile_number),
    "remove_robots": st.one_of(st.integers(1, 5), hostile_number),
    "remove_wall": st.sampled_from(["door", "nope", ""]),
    "swap_floors": st.lists(st.sampled_from(["nest", "slow", "fast", "x"]), max_size=3)})
group = st.fixed_dictionaries({"count": st.one_of(st.integers(0, 20), hostile_number)},
                              optional={"rects": st.lists(rect, max_size=3), "polygon": polygon})
region = st.fixed_dictionaries({"name": st.sampled_from(["nest", "a", "b", ""]), "kind": st.sampled_from(
    ["nest", "area", "x"]), "rect": rect}, optional={"floor": st.sampled_from(["nest", "slow", "fast"])})
SCENARIO_SPECIAL = {
    "boundary.polygon": polygon, "boundary.rect": rect, "robots.start": rect, "walls": st.lists(wall, max_size=4),
    "events": st.one_of(st.lists(event, max_size=4), st.just([{"at": 1, "remove_robots": 1}] * 10_001)),
    "items.groups": st.lists(group, max_size=3), "regions": st.lists(region, max_size=3),
    "items.place": st.lists(rect, max_size=3), "robots.count": st.one_of(st.integers(1, 8), hostile_number),
    "robots.types": st.dictionaries(st.sampled_from(["a", "b"]), st.fixed_dictionaries(
        {"count": st.one_of(st.integers(0, 4), hostile_number)}, optional={"floor_speed": st.dictionaries(
            st.sampled_from(["nest", "slow", "x"]), hostile_number, max_size=2)}), max_size=2)}


def _set_path(doc: dict, path: str, value, delete: bool = False):
    # a copy: strategies such as st.just({}) hand out one shared object, and setting it under two
    # keys (robots = {}, then robots.types = the same {}) would make the document contain itself
    value = copy.deepcopy(value)
    parts = path.split(".")
    node = doc
    for p in parts[:-1]:
        if not isinstance(node.get(p), dict):
            node[p] = {}
        node = node[p]
    if delete:
        node.pop(parts[-1], None)
    else:
        node[parts[-1]] = value


_BASE_SCENARIOS: list = []


def scenario_case():
    """A hostile scenario: a shipped one (a few robots) with 0-4 mutations, as TOML text, and for
    some the text damaged (truncated, a key twice, a NUL, an invalid UTF-8 byte, a stray bracket)."""
    if not _BASE_SCENARIOS:
        _BASE_SCENARIOS.extend(tomllib.loads(p.read_text()) for p in sorted((ROOT / "models").glob("*/scenarios/*.toml")))
    mutation = st.tuples(st.sampled_from(SCENARIO_KEYS), st.sampled_from(["set", "special", "special", "delete"]),
                         hostile)

    @st.composite
    def build(draw):
        import copy
        doc = copy.deepcopy(draw(st.sampled_from(_BASE_SCENARIOS)))
        doc["robots"]["count"] = draw(st.integers(1, 6))
        for key, how, value in draw(st.lists(mutation, max_size=4)):
            if how == "delete":
                _set_path(doc, key, None, delete=True)
            elif how == "special" and key in SCENARIO_SPECIAL:
                _set_path(doc, key, draw(SCENARIO_SPECIAL[key]))
            else:
                _set_path(doc, key, value)
        text = toml_text(doc)
        damage = draw(st.sampled_from([None] * 12 + ["truncate", "dup", "bytes"]))
        if damage == "truncate":
            text = text[: draw(st.integers(0, len(text)))]
        elif damage == "dup":
            text = text + text.split("\n", 1)[0] + "\n"
        elif damage == "bytes":
            i = draw(st.integers(0, len(text)))
            text = text[:i] + draw(st.sampled_from(["\x00", "\udcff", "[[", "= =", "\r", '"""'])) + text[i:]
        return text
    return build()


EXP_MODELS = [str(ROOT / "models/ch4/sleep.endo"), str(ROOT / "models/ch5/hibas.endo"), "nope.endo", "",
              "/etc/passwd", str(ROOT / "models"), "../../../../etc/passwd"]
EXP_SCENARIOS = ["ch4/octagon", "ch5/two_area", "nope", "", "/etc/passwd", "{hostile_scenario}",
                 str(ROOT / "models/ch4/scenarios/octagon.toml")]
EXP_PARAMS = ["gamma_A", "Th_A", "nope", "set.robots.count", "set.ticks", "set.items.count", "set.nope",
              "set.boundary.octagon", "set.robots.speed", ""]


EXP_KEYS = ["name", "replicates", "seed", "record_samples", "conditions", "sweeps", "stop_when_consistent",
            "unknown", "conditions.0.name", "conditions.0.model", "conditions.0.scenario", "conditions.0.robots",
            "conditions.0.ticks", "conditions.0.params", "conditions.0.set", "conditions.0.unknown",
            "sweeps.0.name", "sweeps.0.model", "sweeps.0.scenario", "sweeps.0.param", "sweeps.0.values",
            "sweeps.0.values.from", "sweeps.0.values.to", "sweeps.0.values.step", "sweeps.0.robots", "sweeps.0.ticks",
            "sweeps.0.params", "sweeps.0.set"]


def _set_exp(doc: dict, path: str, value, delete: bool = False):
    """Like _set_path, with list indices (``conditions.0.robots``)."""
    value = copy.deepcopy(value)
    parts = path.split(".")
    node = doc
    for p in parts[:-1]:
        if p.isdigit():
            if not isinstance(node, list) or not node:
                return
            node = node[0]
        else:
            if not isinstance(node, dict):
                return
            if not isinstance(node.get(p), (dict, list)):
                node[p] = {}
            node = node[p]
    if not isinstance(node, dict):
        return
    if delete:
        node.pop(parts[-1], None)
    else:
        node[parts[-1]] = value


def experiment_case():
    """A hostile experiment file: a small valid one (a condition and a sweep, 1-2 replicates of a
    few ticks, 2 robots) with 0-3 mutations: keys set to hostile values or removed, sweeps with
    hostile ranges and values, hostile models, scenarios (one a hostile scenario file of its
    own), parameters and set keys; for some, the text truncated."""
    rng_value = st.fixed_dictionaries({
        "from": st.one_of(st.just(0.0), hostile_number),
        "to": st.one_of(st.sampled_from([0.5, 1.0, 2.0, 1e4, 1e21, float("inf"), float("nan"), -1.0]), hostile_number),
        "step": st.one_of(st.sampled_from([0.5, 1.0, 0.0, -1.0, 1e-300, 1e-9, float("nan")]), hostile_number)},
        optional={"x": hostile_number})
    special = {
        "sweeps.0.values": st.one_of(rng_value, st.lists(st.one_of(st.sampled_from([0.1, 0.2, 0.5]), hostile_number),
                                                         max_size=3), st.just([]), st.just([1.0000001, 1.0000002])),
        "conditions.0.model": st.sampled_from(EXP_MODELS), "sweeps.0.model": st.sampled_from(EXP_MODELS),
        "conditions.0.scenario": st.sampled_from(EXP_SCENARIOS), "sweeps.0.scenario": st.sampled_from(EXP_SCENARIOS),
        "sweeps.0.param": st.sampled_from(EXP_PARAMS),
        "conditions.0.robots": st.lists(st.one_of(st.integers(1, 3), hostile_number), max_size=3),
        "conditions.0.params": st.dictionaries(st.sampled_from(EXP_PARAMS[:3]), st.one_of(st.just(0.3), hostile_number),
                                               max_size=2),
        "conditions.0.set": st.dictionaries(st.sampled_from([p[4:] for p in EXP_PARAMS if p.startswith("set.")]),
                                            st.one_of(st.just(3), hostile), max_size=2),
        "conditions.0.name": st.sampled_from(["d", "g=0.1", "", "x" * 300]),
        "sweeps.0.name": st.sampled_from(["c", "g", "", "x" * 300]),
        "stop_when_consistent": st.fixed_dictionaries({
            "metric": st.sampled_from(["energy", "nope", ""]), "min_replicates": st.one_of(st.just(3), hostile_number),
            "threshold": hostile_number}),
        "name": st.sampled_from(["../x", "", ".hidden", "a/b", "x" * 200, "e\x01"]),
        "replicates": st.one_of(st.integers(1, 3), hostile_number),
    }
    mutation = st.tuples(st.sampled_from(EXP_KEYS), st.sampled_from(["set", "special", "special", "delete"]), hostile)

    @st.composite
    def build(draw):
        model = draw(st.sampled_from(EXP_MODELS[:2]))
        scenario = "ch4/octagon" if "sleep" in model else "ch5/two_area"
        doc = {"name": "e", "replicates": draw(st.sampled_from([1, 1, 1, 2])), "seed": draw(st.integers(0, 5))}
        cond = {"name": "c", "model": model, "scenario": scenario, "robots": [2], "ticks": draw(st.integers(1, 8))}
        sweep = {"name": "g", "model": model, "scenario": scenario, "param": "gamma_A" if "sleep" in model else
                 draw(st.sampled_from(["set.robots.speed", "set.sensors.camera"])),
                 "values": draw(st.sampled_from([[0.1], [0.1, 0.3], {"from": 0.5, "to": 1.0, "step": 0.5}])),
                 "robots": [2], "ticks": draw(st.integers(1, 8))}
        which = draw(st.sampled_from(["conditions", "conditions", "sweeps", "sweeps", "both"]))
        if which in ("conditions", "both"):
            doc["conditions"] = [cond]
        if which in ("sweeps", "both"):
            doc["sweeps"] = [sweep]
        for key, how, value in draw(st.lists(mutation, min_size=draw(st.sampled_from([0, 1, 1, 1, 1, 2])),
                                             max_size=3)):
            if how == "delete":
                _set_exp(doc, key, None, delete=True)
            elif how == "special" and key in special:
                _set_exp(doc, key, draw(special[key]))
            else:
                _set_exp(doc, key, value)
        text = toml_text(doc)
        if draw(st.sampled_from([False] * 15 + [True])):
            text = text[: draw(st.integers(0, len(text)))]
        return text
    return build()


def _warm_up():
    """Import, compile and load everything the cases use, once, in the parent (the children are
    forked from it and find it all in memory)."""
    import endocrine
    from endocrine.lab.cli import main as cli_main  # noqa: F401
    for m in ("models/ch4/sleep.endo", "models/ch5/hibas.endo"):
        endocrine.compile_model(str(ROOT / m))
        endocrine.compile_model(str(ROOT / m), checked=True)       # what an experiment's replicates use
    endocrine.run(str(ROOT / "models/ch4/sleep.endo"), "ch4/octagon", robots=2, ticks=5)
    endocrine.run(str(ROOT / "models/ch5/hibas.endo"), "ch5/two_area", robots=2, ticks=5)


def _case_in_child(fmt: str, case_dir: Path) -> dict:
    """What one case does (in the forked child): the command a user would run on the file."""
    from click.testing import CliRunner
    from endocrine.lab.cli import main as cli_main
    f = case_dir / "case.toml"
    if fmt == "selftest-spin":          # the harness's own check: a case that never ends
        while True:
            pass
    if fmt == "scenario":
        model = str(ROOT / ("models/ch5/hibas.endo" if "area" in f.read_text(errors="replace") else
                            "models/ch4/sleep.endo"))
        argv = ["run", model, "--scenario", str(f), "--ticks", "20", "-q"]
    else:
        argv = ["experiment", str(f), "--out", str(case_dir / "out"), "-q"]
    res = CliRunner().invoke(cli_main, argv, catch_exceptions=True)
    out = {"exit": res.exit_code}
    exc = res.exception
    if exc is not None and not isinstance(exc, SystemExit):
        out["traceback"] = "".join(traceback.format_exception(type(exc), exc, res.exc_info[2]))[-3000:]
    elif "Traceback" in res.output or "Traceback" in (res.stderr or ""):
        out["traceback"] = (res.stderr or res.output)[-3000:]
    elif res.exit_code not in (0, 1, 2):
        out["traceback"] = f"exit status {res.exit_code}: {(res.stderr or '')[-1000:]}"
    elif res.exit_code == 1 and fmt == "scenario" and not any(s in (res.stderr or "") for s in (str(f), "scenario '")):
        out["unnamed"] = (res.stderr or "")[-600:]          # a refusal that names neither file nor scenario
    if fmt == "experiment" and res.exit_code == 0:          # what it stored reads back
        db = case_dir / "out" / "results.sqlite"
        for extra in (["stats", str(db)], ["export", str(db), "-o", str(case_dir / "e.csv")]):
            r = CliRunner().invoke(cli_main, extra, catch_exceptions=True)
            if (r.exception is not None and not isinstance(r.exception, SystemExit)) or r.exit_code not in (0, 1):
                out["traceback"] = f"{extra[0]} after the run: exit {r.exit_code} {r.exception!r}"
    return out


class Worker:
    """A child forked from the warmed-up campaign process that runs cases one after another.
    Before each case it sets its own RLIMIT_CPU soft limit to the CPU it has used so far plus
    the case's allowance, so the kernel stops (SIGXCPU) a case that runs past it; this process
    keeps a wall-clock limit too (a case that sleeps, or one that catches SIGXCPU). A killed
    worker is a hang of the case it was running; the next case gets a fresh worker. Workers
    are replaced every ``recycle`` cases, so that no case sees much of another's leftovers."""

    def __init__(self, fmt: str, cpu_limit: float, wall_limit: float, recycle: int = 100):
        self.fmt, self.cpu_limit, self.wall_limit, self.recycle = fmt, cpu_limit, wall_limit, recycle
        self.pid = None
        self.used = 0

    def _start(self):
        c_read, p_write = os.pipe()         # cases: this process -> the worker
        p_read, c_write = os.pipe()         # results: the worker -> this process
        pid = os.fork()
        if pid == 0:
            os.close(p_write)
            os.close(p_read)
            self._serve(c_read, c_write)
            os._exit(0)
        os.close(c_read)
        os.close(c_write)
        self.pid, self.tx, self.rx, self.used, self.buf = pid, p_write, p_read, 0, b""

    def _serve(self, rx: int, tx: int):
        import resource
        inp = os.fdopen(rx, "r")
        try:
            for line in inp:
                case_dir = Path(line.strip())
                r = resource.getrusage(resource.RUSAGE_SELF)
                used = r.ru_utime + r.ru_stime
                soft = int(used + self.cpu_limit) + 1
                resource.setrlimit(resource.RLIMIT_CPU, (soft, resource.getrlimit(resource.RLIMIT_CPU)[1]))
                try:
                    res = _case_in_child(self.fmt, case_dir)
                except BaseException as e:          # noqa: BLE001 - the harness itself failed
                    res = {"exit": -1, "traceback": "".join(traceback.format_exception(e))[-3000:]}
                os.write(tx, (json.dumps(res) + "\n").encode())
        finally:
            os._exit(0)

    def stop(self):
        if self.pid is not None:
            with contextlib.suppress(OSError):
                os.close(self.tx)
            with contextlib.suppress(OSError):
                os.kill(self.pid, signal.SIGKILL)
            with contextlib.suppress(OSError):
                os.waitpid(self.pid, 0)
            with contextlib.suppress(OSError):
                os.close(self.rx)
            self.pid = None

    def run(self, case_dir: Path) -> dict:
        if self.pid is None or self.used >= self.recycle:
            self.stop()
            self._start()
        self.used += 1
        os.write(self.tx, (str(case_dir) + "\n").encode())
        t0 = time.monotonic()
        while b"\n" not in self.buf:
            ready, _, _ = select.select([self.rx], [], [], 0.5)
            if ready:
                chunk = os.read(self.rx, 1 << 16)
                if chunk:
                    self.buf += chunk
                    continue
            done, status = os.waitpid(self.pid, os.WNOHANG)
            if done:                                   # the worker died on this case
                self.pid = None
                os.close(self.tx)
                os.close(self.rx)
                if os.WIFSIGNALED(status):
                    sig = os.WTERMSIG(status)
                    if sig in (signal.SIGXCPU, signal.SIGKILL):
                        return {"hang": f"killed by {signal.Signals(sig).name} after {self.cpu_limit:g} s of CPU"}
                    return {"traceback": f"the process died of {signal.Signals(sig).name}"}
                return {"traceback": f"the process exited {os.WEXITSTATUS(status)} in the middle of the case"}
            if time.monotonic() - t0 > self.wall_limit:
                self.stop()
                return {"hang": f"still running after {self.wall_limit:.0f} s of wall time (killed)"}
        line, self.buf = self.buf.split(b"\n", 1)
        return json.loads(line.decode())


def _memory_limit() -> int:
    """The RLIMIT_AS a forked case gets: the campaign process's address space now (Numba's and
    LLVM's mappings included, which a child shares) plus 4 GiB for the case."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmSize:"):
                return int(line.split()[1]) * 1024 + (4 << 30)
    except OSError:
        pass
    return 16 << 30


class ForkPerCase:
    """A fork server: the campaign process has imported and warmed up endocrine once; for each
    case it ``os.fork()``s a child that sets its own RLIMIT_CPU (the case's allowance: a forked
    child's CPU time starts at 0) and RLIMIT_AS before running the case, and writes its result
    to a pipe. This process waits with a wall-clock limit, SIGKILLs the child past it, and
    classifies the outcome as :class:`Worker` does (a child killed by SIGXCPU or SIGKILL: a hang;
    by another signal or exiting mid-case: a failure). No case sees another's leftovers."""

    def __init__(self, fmt: str, cpu_limit: float, wall_limit: float, memory_limit: int | None = None):
        self.fmt, self.cpu_limit, self.wall_limit = fmt, cpu_limit, wall_limit
        if fmt == "scenario":           # the command line's own path run once here, so every child has it loaded
            warm = Path(tempfile.mkdtemp(prefix="endocrine-fuzz-warm-"))
            for sc in ("models/ch4/scenarios/octagon.toml", "models/ch5/scenarios/two_area.toml"):
                shutil.copy(ROOT / sc, warm / "case.toml")
                _case_in_child(fmt, warm)
            shutil.rmtree(warm, ignore_errors=True)
        if fmt in ("scenario", "experiment"):
            import gc
            gc.freeze()                 # the warmed-up objects: not traversed (so not copied) by a child's collector
        self.memory_limit = memory_limit or _memory_limit()

    def run(self, case_dir: Path) -> dict:
        import resource
        rx, tx = os.pipe()
        pid = os.fork()
        if pid == 0:                                   # the child: one case, then _exit
            os.close(rx)
            try:
                cpu = int(math.ceil(self.cpu_limit))
                resource.setrlimit(resource.RLIMIT_CPU, (cpu, cpu + 5))
                resource.setrlimit(resource.RLIMIT_AS, (self.memory_limit, self.memory_limit))
                try:
                    res = _case_in_child(self.fmt, case_dir)
                except BaseException as e:             # noqa: BLE001 - the harness itself failed
                    res = {"exit": -1, "traceback": "".join(traceback.format_exception(e))[-3000:]}
                data = (json.dumps(res) + "\n").encode()
                while data:
                    data = data[os.write(tx, data):]
            finally:
                os._exit(0)
        os.close(tx)
        buf, t0, status = b"", time.monotonic(), None
        try:
            while True:
                left = self.wall_limit - (time.monotonic() - t0)
                if left <= 0:
                    os.kill(pid, signal.SIGKILL)
                    os.waitpid(pid, 0)
                    return {"hang": f"still running after {self.wall_limit:.0f} s of wall time (killed)"}
                ready, _, _ = select.select([rx], [], [], min(left, 0.5))
                if ready:
                    chunk = os.read(rx, 1 << 16)
                    if chunk:
                        buf += chunk
                        continue
                    _, status = os.waitpid(pid, 0)       # EOF: the child has ended (or closed the pipe)
                    break
        finally:
            os.close(rx)
        if b"\n" in buf:
            return json.loads(buf.split(b"\n", 1)[0].decode())
        if os.WIFSIGNALED(status):
            sig = os.WTERMSIG(status)
            if sig in (signal.SIGXCPU, signal.SIGKILL):
                return {"hang": f"killed by {signal.Signals(sig).name} after {self.cpu_limit:g} s of CPU"}
            return {"traceback": f"the process died of {signal.Signals(sig).name}"}
        return {"traceback": f"the process exited {os.WEXITSTATUS(status)} in the middle of the case"}

    def stop(self):
        pass


def run_formats(fmt: str, n_inputs: int, seed: int, out: Path, cpu_limit: float = 20.0, wall_limit: float = 300.0,
                progress_every: int = 500, max_seconds: float | None = None, isolation: str = "worker",
                record_outcomes: list | None = None) -> dict:
    """The campaign for one file format, ``scenario`` (``endocrine run MODEL --scenario FILE``)
    or ``experiment`` (``endocrine experiment FILE``, then ``stats`` and ``export`` of what it
    stored)."""
    tmp = Path(tempfile.mkdtemp(prefix=f"endocrine-fuzz-{fmt}-"))
    _warm_up()                      # (the user's kernel cache: the two models' kernels, compiled once)
    counts = {"inputs": 0, "hangs": 0, "tracebacks": 0, "unnamed": 0}
    outcomes: dict[str, int] = {}
    examples: list[dict] = []
    kinds: dict[str, int] = {}
    t0 = time.perf_counter()
    hostile_scenario = tmp / "hostile_scenario.toml"
    strategy = scenario_case() if fmt == "scenario" else experiment_case()
    others = scenario_case()
    cfg = dict(deadline=None, database=None, phases=[Phase.generate], suppress_health_check=list(HealthCheck))

    def record(text: str, res: dict):
        counts["inputs"] += 1
        if record_outcomes is not None:       # (each case's classification, for comparing the isolations)
            record_outcomes.append(_classify(res))
        for what, count in (("hang", "hangs"), ("traceback", "tracebacks"), ("unnamed", "unnamed")):
            if what in res:
                counts[count] += 1
                lines = str(res[what]).strip().splitlines()
                key = f"{what}: {lines[-1][:200] if lines else ''}"
                kinds[key] = kinds.get(key, 0) + 1
                if kinds[key] <= 2 and len(examples) < 40:
                    examples.append({"what": what, "input": text[:4000], "detail": str(res[what])[-3000:]})
                return
        outcomes[f"exit {res['exit']}"] = outcomes.get(f"exit {res['exit']}", 0) + 1

    def report(force=False):
        if force or counts["inputs"] % progress_every == 0:
            rate = counts["inputs"] / max(1e-9, time.perf_counter() - t0)
            print(f"{fmt}: {counts['inputs']:>6} inputs  {outcomes}  hangs {counts['hangs']}  tracebacks "
                  f"{counts['tracebacks']}  unnamed {counts['unnamed']}  {rate:.1f}/s", flush=True)
            _write_formats(out, fmt, counts, outcomes, kinds, examples, n_inputs, seed, time.perf_counter() - t0,
                           cpu_limit, done=False)

    worker = ForkPerCase(fmt, cpu_limit, wall_limit) if isolation == "fork-per-case" else \
        Worker(fmt, cpu_limit, wall_limit)
    k = 0
    stopped = False
    while counts["inputs"] < n_inputs and not stopped:
        @hseed(seed * 1_000_039 + k + (0 if fmt == "scenario" else 7_777_777))
        @settings(max_examples=min(200, n_inputs - counts["inputs"]), **cfg)
        @given(strategy, others)
        def body(text, other):
            case_dir = tmp / "case"
            if case_dir.exists():
                shutil.rmtree(case_dir)
            case_dir.mkdir()
            hostile_scenario.write_bytes(other.encode("utf-8", "surrogateescape"))
            text = text.replace("{hostile_scenario}", str(hostile_scenario))
            (case_dir / "case.toml").write_bytes(text.encode("utf-8", "surrogateescape"))
            record(text, worker.run(case_dir))
            report()
        body()
        k += 1
        if max_seconds is not None and time.perf_counter() - t0 > max_seconds:
            print(f"stopping: the time limit of {max_seconds:.0f} s is reached", flush=True)
            stopped = True
    worker.stop()
    report(force=True)
    result = _write_formats(out, fmt, counts, outcomes, kinds, examples, n_inputs, seed, time.perf_counter() - t0,
                            cpu_limit, done=not stopped)
    shutil.rmtree(tmp, ignore_errors=True)
    return result


def _classify(res: dict) -> str:
    """A case's outcome in one word: traceback, hang, unnamed (a refusal naming no file) or exit N."""
    for what in ("hang", "traceback", "unnamed"):
        if what in res:
            return what
    return f"exit {res['exit']}"


def _write_formats(out, fmt, counts, outcomes, kinds, examples, n_inputs, seed, seconds, cpu_limit, done) -> dict:
    import hypothesis
    result = {"format": fmt, "done": done, "requested": n_inputs, **counts,
              "failures": counts["hangs"] + counts["tracebacks"] + counts["unnamed"],
              "outcomes": dict(sorted(outcomes.items())), "failure_kinds": kinds, "examples": examples,
              "seed": seed, "cpu_limit_s": cpu_limit, "seconds": round(seconds, 1),
              "hypothesis": hypothesis.__version__, "python": platform.python_version(),
              "machine": f"{platform.machine()}, {os.cpu_count()} cores"}
    out.write_text(json.dumps(result, indent=2) + "\n")
    return result


def compare_isolations(fmt: str, n: int, seed: int, out: Path, cpu_limit: float) -> int:
    """The same ``n`` cases (same seed, so the same documents) run fork-per-case and in the older
    worker mode: each case's classification side by side, the CPU and wall time of each."""
    rows = {}
    tmp_out = Path(tempfile.mkdtemp(prefix="endocrine-fuzz-compare-"))
    for isolation in ("fork-per-case", "worker"):
        seen: list[str] = []
        r0 = resource_usage()
        t0 = time.perf_counter()
        res = run_formats(fmt, n, seed, tmp_out / f"{isolation}.json", cpu_limit=cpu_limit, isolation=isolation,
                          record_outcomes=seen, progress_every=10 ** 9)
        r1 = resource_usage()
        rows[isolation] = {"outcomes": res["outcomes"], "failures": res["failures"], "per_case": seen,
                           "wall_s": round(time.perf_counter() - t0, 1),
                           "cpu_s": round(r1 - r0, 1)}
    a, b = rows["fork-per-case"]["per_case"], rows["worker"]["per_case"]
    differ = [k for k, (x, y) in enumerate(zip(a, b)) if x != y]
    result = {"format": fmt, "cases": n, "seed": seed, "identical": not differ and len(a) == len(b) == n,
              "differing_cases": differ[:50],
              **{iso: {k: v for k, v in r.items() if k != "per_case"} for iso, r in rows.items()},
              "python": platform.python_version(), "machine": f"{platform.machine()}, {os.cpu_count()} cores"}
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps({k: v for k, v in result.items() if k != "differing_cases"}, indent=2))
    shutil.rmtree(tmp_out, ignore_errors=True)
    return 0 if result["identical"] else 1


def resource_usage() -> float:
    """CPU seconds (user + system) of this process and its waited-for children so far."""
    import resource
    s, c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--inputs", type=int, default=100_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "fuzz-result.json")
    ap.add_argument("--max-seconds", type=float, default=None, help="stop (and say so) after this long")
    ap.add_argument("--format", choices=["models", "scenario", "experiment"], default="models",
                    help="models: the front-end campaign (grammar, mutants, command lines); scenario / experiment: "
                         "hostile TOML files, each case in a forked child under RLIMIT_CPU")
    ap.add_argument("--cpu-limit", type=float, default=20.0, help="--format scenario/experiment: CPU seconds per case")
    ap.add_argument("--isolation", choices=["fork-per-case", "worker"], default="worker",
                    help="--format scenario/experiment: worker (a worker forked from the warmed-up campaign process "
                         "runs 100 cases in turn, its RLIMIT_CPU raised before each; the faster: docs/fuzzing.md) or "
                         "fork-per-case (a child forked for each case, setting its own RLIMIT_CPU and RLIMIT_AS)")
    ap.add_argument("--compare-isolations", action="store_true",
                    help="run the --inputs cases (same seed) in both isolations and say whether every case is "
                         "classified alike")
    a = ap.parse_args(argv)
    if a.compare_isolations:
        return compare_isolations(a.format, a.inputs, a.seed, a.out, a.cpu_limit)
    if a.format != "models":
        out = a.out if a.out != ROOT / "benchmarks" / "fuzz-result.json" else \
            ROOT / "benchmarks" / f"fuzz-{a.format}-result.json"
        res = run_formats(a.format, a.inputs, a.seed, out, cpu_limit=a.cpu_limit, max_seconds=a.max_seconds,
                          isolation=a.isolation)
        print(json.dumps({k: res[k] for k in ("inputs", "outcomes", "hangs", "tracebacks", "unnamed", "seconds")},
                         indent=2))
        return 0 if res["failures"] == 0 else 1
    res = run(a.inputs, a.seed, a.out, max_seconds=a.max_seconds)
    print(json.dumps({k: res[k] for k in ("inputs", "by_kind", "outcomes", "failures", "seconds")}, indent=2))
    return 0 if res["failures"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
