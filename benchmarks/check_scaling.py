"""How `check` scales with the size of a model: seconds per model of 1,000 to 10,000 lines, for
shapes that once were quadratic (many parameters, parameters and derived values defined in
reverse order, many hormones), and where the time goes (parse, lower, the rest).

Then inputs with syntax errors (issue 22: a 100,000-character doc string followed by a syntax
error took over 59 s): a long doc string (in the header, a parameter, a state) followed by a
stray quote, a half-typed line, a guard ending in 'and'; and many broken definitions. Each is
timed through `check` and through the language server's analysis (the Workspace, as an editor's
didChange runs it), at three sizes, to show the time grows linearly.

    python benchmarks/check_scaling.py [--sizes 1000,3000,10000] [--doc-sizes 10000,30000,100000]

Each figure is the best of 3 runs in one process (the parser is built before timing).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

HDR = "model big host foraging\ninput avoiding: bool\ninput demand: float\n"


def shapes(n: int) -> dict[str, str]:
    return {
        "params": HDR + "".join(f"param p{i} = 0.5\n" for i in range(n)),
        "params, reverse chain": HDR + "".join(f"param p{i} = p{i + 1} + 1\n" for i in range(n)) + f"param p{n} = 1\n",
        "lets, reverse chain": HDR + "".join(f"let l{i} = l{i + 1} + 1\n" for i in range(n)) +
        f"let l{n} = demand\noutput speed = clamp(l0, 0, 50)\n",
        "hormones and lets": HDR + "".join(f"hormone h{i} in 0..250 {{ decay 0.99 stimulus 0.5 * avoiding }}\n"
                                           f"let x{i} = h{i} > 3\n" for i in range(n // 2)),
    }


def hostile(n: int) -> dict[str, str]:
    """Models with syntax errors, about n characters long."""
    doc = "x" * n
    tail = "initial s\ns -> t when a\nt -> s when not a\n"
    st = "states { s: idle, t: idle }\n"
    k = max(1, n // 40)
    return {
        "doc in a state, then a stray quote": HDR + f'states {{ s: idle "{doc}", t: idle }}\n"\n' + tail,
        "doc in the header, then 'param q = *'": f'model big "{doc}" host foraging\ninput a: bool\n' + st
        + "param q = * 1\n" + tail,
        "doc in a parameter, then 'input '": HDR + f'param p = 1 "{doc}"\ninput \n' + st + tail,
        "doc in a parameter, then a guard ending in 'and'": HDR + f'param p = 1 "{doc}"\ninput a: bool\n' + st
        + "s -> t when a and\nt -> s when not a\ninitial s\n",
        "many broken parameters": HDR + "".join(f"param p{i} = * {i}\nparam q{i} = {i}\n" for i in range(k)),
    }


def best(f, k=3):
    out = []
    for _ in range(k):
        t0 = time.perf_counter()
        f()
        out.append(time.perf_counter() - t0)
    return min(out)


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="1000,3000,10000")
    ap.add_argument("--doc-sizes", default="10000,30000,100000")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "check-scaling-result.json")
    a = ap.parse_args(argv)
    from endocrine.lang.frontend import check_text
    from endocrine.lang.lower import lower
    from endocrine.lang.parse import parse, parser
    from endocrine.lang.source import Source
    parser()
    rows = []
    for n in [int(x) for x in a.sizes.split(",")]:
        for name, text in shapes(n).items():
            res = check_text(text)
            assert not res.errors, res.errors[:3]
            lines = text.count("\n")
            total = best(lambda: check_text(text))
            t_parse = best(lambda: parse(Source("x", text)))
            tree, _ = parse(Source("x", text))
            t_lower = best(lambda: lower(tree, "x"))
            rows.append({"shape": name, "lines": lines, "check_s": round(total, 3), "parse_s": round(t_parse, 3),
                         "lower_s": round(t_lower, 3), "us_per_line": round(total / lines * 1e6, 1)})
            print(f"{name:<22} {lines:>6} lines  check {total:6.2f} s  (parse {t_parse:5.2f}, lower {t_lower:5.2f})"
                  f"  {total / lines * 1e6:6.0f} us/line", flush=True)
    from endocrine.lang.lsp import Workspace
    import tempfile
    bad = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in [int(x) for x in a.doc_sizes.split(",")]:
            for name, text in hostile(n).items():
                res = check_text(text)
                assert res.errors, name
                path = str(Path(tmp) / "big.endo")
                Path(path).write_text(text)

                def lsp():
                    ws = Workspace([tmp])
                    ws.open(path, text)
                    ws.diagnostics(path)
                total = best(lambda: check_text(text))
                t_lsp = best(lsp)
                bad.append({"shape": name, "chars": len(text), "errors": len(res.errors), "check_s": round(total, 3),
                            "lsp_s": round(t_lsp, 3)})
                print(f"{name:<48} {len(text):>7} chars  {len(res.errors):>4} errors  check {total:6.3f} s"
                      f"  lsp analysis {t_lsp:6.3f} s", flush=True)
    a.out.write_text(json.dumps({"python": platform.python_version(), "machine": platform.machine(),
                                 "rows": rows, "syntax_errors": bad}, indent=2) + "\n")


if __name__ == "__main__" and "--c-generation" not in sys.argv[1:]:    # that one: c_generation_scaling, at the end
    main()


# ---- C generation (issue 22 item 3): `compile --target c` near linear in the hormones ----------------
def c_generation_scaling(argv=None):
    """CPU seconds for the C of a model of N hormones (``hormone hK in 0..250 { decay 0.99
    stimulus 0.5 * avoiding }``): the front end (``check_text``) and ``generate_c`` apart, each
    the best of 3 (1 above 1,000 hormones), for N in --sizes (default 500,1000,2000,3000);
    then the whole command, ``python -m endocrine compile --target c FILE -o OUT`` in a fresh
    process (start-up and imports included), the best of --runs (default 3): its CPU seconds
    (user + system, from ``os.wait4``) and its wall seconds. CPU time, not wall time, is the
    figure: the machine may be shared (the load average is recorded with each row).

        python benchmarks/check_scaling.py --c-generation [--sizes 500,1000,2000,3000] [--runs 3]
                                           [--baseline DIR]

    ``--baseline DIR``: the same figures for another copy of the sources (``git archive`` of an
    older commit into DIR), measured in the same run: every figure of both comes from fresh
    processes taken in turn (new, old, new, old, ...), so that both see the same load; the JSON
    then has each one's runs and medians as well as their best.
    """
    ap = argparse.ArgumentParser()
    ap.add_argument("--c-generation", action="store_true")
    ap.add_argument("--sizes", default="500,1000,2000,3000")
    ap.add_argument("--runs", type=int, default=3, help="runs of the whole command per size (the best counts)")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "c-generation-scaling-result.json")
    ap.add_argument("--baseline", type=Path, default=None,
                    help="another source tree (e.g. `git archive` of an older commit) measured in turn with this one")
    a = ap.parse_args(argv)
    if a.baseline is not None:
        return _compare(a)
    from endocrine.backend.c import generate_c
    from endocrine.lang.frontend import check_text

    def cpu(f, k):
        out = []
        for _ in range(k):
            t0 = time.process_time()
            f()
            out.append(time.process_time() - t0)
        return min(out)
    rows = []
    for n in [int(x) for x in a.sizes.split(",")]:
        text = HDR + "".join(f"hormone h{i} in 0..250 {{ decay 0.99 stimulus 0.5 * avoiding }}\n" for i in range(n))
        k = 3 if n <= 1000 else 1
        res = check_text(text)
        assert not res.errors, res.errors[:3]
        t_check = cpu(lambda: check_text(text), k)
        t_gen = cpu(lambda: generate_c(res.model), k)
        cmd_cpu, cmd_wall = command(text, a.runs)
        rows.append({"hormones": n, "check_cpu_s": round(t_check, 3), "generate_c_cpu_s": round(t_gen, 3),
                     "ms_per_hormone": round(t_gen / n * 1e3, 3), "command_cpu_s": round(cmd_cpu, 3),
                     "command_wall_s": round(cmd_wall, 3), "load_average": round(os.getloadavg()[0], 1)})
        print(f"{n:>6} hormones  check {t_check:6.2f} s  C generation {t_gen:6.2f} s  "
              f"({t_gen / n * 1e3:5.2f} ms per hormone; CPU seconds)  the whole command {cmd_cpu:6.2f} s of CPU, "
              f"{cmd_wall:6.2f} s of wall time (load {os.getloadavg()[0]:.1f})", flush=True)
    a.out.write_text(json.dumps({"python": platform.python_version(), "machine": platform.machine(),
                                 "cpu": _cpu_name(), "cores": os.cpu_count(), "rows": rows}, indent=2) + "\n")


def command(text: str, runs: int, tree: Path | None = None) -> tuple[float, float]:
    """The best CPU seconds (user + system) and the best wall seconds of ``endocrine compile
    --target c`` of ``text`` in a fresh Python process (of the sources in ``tree``, else these)."""
    import tempfile
    best_cpu = best_wall = float("inf")
    with tempfile.TemporaryDirectory() as tmp:
        model = Path(tmp) / "big.endo"
        model.write_text(text)
        for _ in range(runs):
            cpu, wall = _one_command(model, tree)
            best_cpu = min(best_cpu, cpu)
            best_wall = min(best_wall, wall)
    return best_cpu, best_wall


def _env(tree: Path | None) -> dict:
    env = dict(os.environ)
    if tree is not None:
        env["PYTHONPATH"] = str(tree) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def _cwd(tree: Path | None) -> str:
    """The folder a process of ``tree`` starts in: ``-m`` and ``-c`` put it first on sys.path,
    before PYTHONPATH, so started here the baseline would import these sources."""
    return str(tree if tree is not None else ROOT)


def _one_command(model: Path, tree: Path | None) -> tuple[float, float]:
    """CPU (user + system, os.wait4) and wall seconds of one ``compile --target c`` of ``model``."""
    import subprocess
    out = model.with_suffix(".h")
    if out.exists():
        out.unlink()
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "endocrine", "compile", "--target", "c", str(model),
                             "-o", str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=_env(tree),
                            cwd=_cwd(tree))
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    err = proc.stderr.read().decode()
    proc.stderr.close()
    assert proc.returncode == 0 and out.stat().st_size > 0, err[-2000:]
    return usage.ru_utime + usage.ru_stime, wall


_STAGES = """
import json, sys, time
from endocrine.backend.c import generate_c
from endocrine.lang.frontend import check_text
from endocrine.lang.parse import parser
parser()
text = open(sys.argv[1]).read()
def cpu(f):
    t0 = time.process_time(); f(); return time.process_time() - t0
res = check_text(text)
assert not res.errors
print(json.dumps({"check": cpu(lambda: check_text(text)), "generate_c": cpu(lambda: generate_c(res.model))}))
"""


def _stages(model: Path, tree: Path | None) -> dict:
    """The CPU seconds of check_text and of generate_c (after one warm-up check) in a fresh
    process of the sources in ``tree`` (else these)."""
    import subprocess
    out = subprocess.run([sys.executable, "-c", _STAGES + "\nimport endocrine\nprint(endocrine.__file__)",
                          str(model)], capture_output=True, text=True, env=_env(tree), cwd=_cwd(tree), check=True)
    res, where = out.stdout.splitlines()[-2:]
    assert Path(where).resolve().parent.parent == Path(_cwd(tree)).resolve(), (where, tree)
    return json.loads(res)


def _compare(a) -> None:
    import statistics
    import tempfile
    trees = {"this": None, "baseline": a.baseline.resolve()}
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in [int(x) for x in a.sizes.split(",")]:
            model = Path(tmp) / f"big{n}.endo"
            model.write_text(HDR + "".join(f"hormone h{i} in 0..250 {{ decay 0.99 stimulus 0.5 * avoiding }}\n"
                                           for i in range(n)))
            runs = {k: {"check_cpu_s": [], "generate_c_cpu_s": [], "command_cpu_s": [], "command_wall_s": []}
                    for k in trees}
            loads = []
            for _ in range(a.runs):
                for k, tree in trees.items():
                    st = _stages(model, tree)
                    cpu, wall = _one_command(model, tree)
                    r = runs[k]
                    r["check_cpu_s"].append(round(st["check"], 3))
                    r["generate_c_cpu_s"].append(round(st["generate_c"], 3))
                    r["command_cpu_s"].append(round(cpu, 3))
                    r["command_wall_s"].append(round(wall, 3))
                    loads.append(os.getloadavg()[0])
            row = {"hormones": n, "load_average": [round(min(loads), 1), round(max(loads), 1)]}
            for k, r in runs.items():
                row[k] = {"runs": r, "best": {m: min(v) for m, v in r.items()},
                          "median": {m: round(statistics.median(v), 3) for m, v in r.items()}}
            rows.append(row)
            for k in trees:
                b, md = row[k]["best"], row[k]["median"]
                print(f"{n:>6} hormones  {k:<8}  check {b['check_cpu_s']:5.2f} s (median {md['check_cpu_s']:5.2f})  "
                      f"C generation {b['generate_c_cpu_s']:5.2f} s (median {md['generate_c_cpu_s']:5.2f})  "
                      f"the whole command {b['command_cpu_s']:5.2f} s of CPU (median {md['command_cpu_s']:5.2f}), "
                      f"{b['command_wall_s']:5.2f} s wall  (load {row['load_average'][0]}-{row['load_average'][1]})",
                      flush=True)
    a.out.write_text(json.dumps({"python": platform.python_version(), "machine": platform.machine(),
                                 "cpu": _cpu_name(), "cores": os.cpu_count(), "baseline": str(a.baseline),
                                 "rows": rows}, indent=2) + "\n")


def _cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


if __name__ == "__main__" and "--c-generation" in sys.argv[1:]:
    c_generation_scaling()
