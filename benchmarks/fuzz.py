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
"""
from __future__ import annotations

import argparse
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

from endocrine import ir  # noqa: E402
from endocrine.diagnostics import CATALOG, render  # noqa: E402
from endocrine.frontend import check_bytes  # noqa: E402
from endocrine.parse import MAX_DEPTH  # noqa: E402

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
            from endocrine.codegen import generate
            source, _ = generate(m)
            compile(source, "kernel", "exec")
        except BaseException as e:       # noqa: BLE001
            return self.fail(kind, "Python code generation raised", data, e)
        try:
            from endocrine.codegen_c import generate_c
            generate_c(m)
        except BaseException as e:       # noqa: BLE001
            return self.fail(kind, "C code generation raised", data, e)
        try:
            from endocrine.verify import verify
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
        from endocrine.cli import main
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


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--inputs", type=int, default=100_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "fuzz-result.json")
    ap.add_argument("--max-seconds", type=float, default=None, help="stop (and say so) after this long")
    a = ap.parse_args(argv)
    res = run(a.inputs, a.seed, a.out, max_seconds=a.max_seconds)
    print(json.dumps({k: res[k] for k in ("inputs", "by_kind", "outcomes", "failures", "seconds")}, indent=2))
    return 0 if res["failures"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
