"""Fuzz campaign for the language server: structured LSP messages, drawn with Hypothesis, sent
over stdio to real `python -m endocrine lsp` processes.

    python benchmarks/fuzz_lsp.py [--cases 10000] [--seed 0] [--per-server 250] [--cpu-per-case 20]
                                  [--out benchmarks/fuzz-lsp-result.json]

A case is a short sequence of messages: didOpen / didChange (full and incremental, with
ranges anywhere, texts from the bundled models, mutated, half-typed or hostile) / didClose,
and requests (hover, definition, references, completion, signatureHelp, rename,
prepareRename, documentSymbol, formatting, an unknown method) at positions drawn from the
document and from the edges (-1, 2^31 - 1, 2^31, floats, strings, null), with URIs that are
files, missing files, other schemes or not strings, and params of the wrong shape; framed
correctly or with a Content-Length too small or too large, junk between messages, or a body
that is not JSON.

Each case runs under a CPU limit enforced by the kernel, outside Python: the server is a
subprocess, and before each case its RLIMIT_CPU is set (``resource.prlimit`` on its pid) to
the CPU it has used plus ``--cpu-per-case`` seconds, so a case that spins is killed by
SIGXCPU (an alarm inside the server could be swallowed by the code under test). A server
serves ``--per-server`` cases, then a fresh one starts (and after any failure).

The oracle: every request is answered (a result or an error response) within 60 s of wall time
(else: a hang); no answer is an internal error (-32603, a handler that raised); nothing on
the server's stderr is a traceback; the server never dies (SIGXCPU included) and never
reports "Error in server" (a notification handler that raised). Results go to ``--out``;
docs/fuzzing.md ("Language server") has the figures.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import queue
import random
import resource
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))          # the stdio client the tests use (tests/lsp_client.py)

from hypothesis import HealthCheck, Phase, given, settings, seed as hseed, strategies as st  # noqa: E402
from lsp_client import LspProcess, frame  # noqa: E402

WALL = 60.0
SEEDS = [p.read_text() for p in sorted((ROOT / "models").rglob("*.endo"))]
FRAGMENTS = ["input ", "hormone h in 0..250 {", "a -> b when x and", "param p = * 1", "}", "{", "(", '"',
             'model m "' + "x" * 5000 + '" host foraging', "states { s: ", "on enter ", "override ",
             "let x = " + "(" * 80 + "1" + ")" * 80, "\x00", "\u202e", "\ud83d\ude00", "import \"../x.endo\"",
             "emit ", "m.", "in_state(", "relevance(", "\r\n", "\t", "#"]
METHODS = ["textDocument/hover", "textDocument/definition", "textDocument/references", "textDocument/completion",
           "textDocument/signatureHelp", "textDocument/rename", "textDocument/prepareRename",
           "textDocument/documentSymbol", "textDocument/formatting", "endocrine/unknown", "workspace/symbol"]
EDGE_INTS = [-1, 0, 1, 2, 10, 2 ** 31 - 1, 2 ** 31, 2 ** 53, -(2 ** 31)]


# ---- strategies ------------------------------------------------------------------------------
def texts():
    seed_text = st.sampled_from(SEEDS)

    def mutate(args):
        text, cuts, frags = args
        for at, frag in zip(cuts, frags):
            i = at % (len(text) + 1)
            text = text[:i] + frag + text[i:]
        return text

    mutated = st.tuples(seed_text, st.lists(st.integers(0, 10 ** 6), max_size=4),
                        st.lists(st.sampled_from(FRAGMENTS), max_size=4)).map(mutate)
    truncated = st.tuples(seed_text, st.integers(0, 10 ** 6)).map(lambda a: a[0][:a[1] % (len(a[0]) + 1)])
    return st.one_of(mutated, truncated, st.text(max_size=200), st.sampled_from(FRAGMENTS))


def positions(doc_lines: int = 80):
    num = st.one_of(st.integers(0, doc_lines), st.sampled_from(EDGE_INTS))
    odd = st.one_of(st.floats(allow_nan=False, allow_infinity=False), st.text(max_size=3), st.none(),
                    st.booleans())
    good = st.fixed_dictionaries({"line": num, "character": num})
    bad = st.fixed_dictionaries({"line": st.one_of(num, odd), "character": st.one_of(num, odd)})
    return st.one_of(good, good, bad, st.none(), st.just({}))


def uris(tmp: str):
    return st.one_of(st.just(f"file://{tmp}/doc.endo"), st.just(f"file://{tmp}/doc.endo"),
                     st.just(f"file://{tmp}/missing.endo"), st.just("untitled:Untitled-1"),
                     st.just("http://example.invalid/x.endo"), st.just(f"file://{tmp}/%00.endo"),
                     st.text(max_size=10), st.integers(), st.none())


def message(tmp: str):
    uri = uris(tmp)
    pos = positions()
    rng = st.fixed_dictionaries({"start": pos, "end": pos})
    did_open = st.builds(lambda u, t, v: {"method": "textDocument/didOpen", "params": {
        "textDocument": {"uri": u, "languageId": "endo", "version": v, "text": t}}},
        uri, texts(), st.integers(-1, 5))
    full = st.builds(lambda u, t, v: {"method": "textDocument/didChange", "params": {
        "textDocument": {"uri": u, "version": v}, "contentChanges": [{"text": t}]}}, uri, texts(), st.integers(2, 9))
    incr = st.builds(lambda u, r, t: {"method": "textDocument/didChange", "params": {
        "textDocument": {"uri": u, "version": 3}, "contentChanges": [{"range": r, "text": t}]}},
        uri, rng, st.sampled_from(FRAGMENTS + ["", "x", "\n"]))
    close = st.builds(lambda u: {"method": "textDocument/didClose", "params": {"textDocument": {"uri": u}}}, uri)
    req = st.builds(lambda m, u, p, name, inc: {"id": True, "method": m, "params": {
        "textDocument": {"uri": u}, "position": p, "newName": name, "context": {"includeDeclaration": inc},
        "options": {"tabSize": 4, "insertSpaces": True}, "query": ""}},
        st.sampled_from(METHODS), uri, pos, st.sampled_from(["x", "renamed", "model", "", "1a", "a" * 300]),
        st.booleans())
    wrong_shape = st.builds(lambda m, p: {"id": True, "method": m, "params": p}, st.sampled_from(METHODS),
                            st.one_of(st.none(), st.integers(), st.text(max_size=5), st.lists(st.integers(), max_size=2),
                                      st.just({"textDocument": 5})))
    return st.one_of(did_open, full, incr, close, req, req, req, wrong_shape)


def framing():
    return st.one_of(st.just(("ok", 0)), st.just(("ok", 0)), st.just(("ok", 0)),
                     st.tuples(st.just("delta"), st.sampled_from([-1, -5, -30, 1, 7, 200])),
                     st.tuples(st.just("junk"), st.sampled_from([0, 1, 2])),
                     st.tuples(st.just("notjson"), st.just(0)))


def cases(tmp: str):
    return st.lists(st.tuples(message(tmp), framing()), min_size=1, max_size=5)


# ---- the server --------------------------------------------------------------------------------
class Server(LspProcess):
    """The server under test (tests/lsp_client.py), initialised, with its CPU time and limit."""

    def __init__(self, cwd: str):
        super().__init__(cwd)
        self.next_id = 1000
        self.send({"jsonrpc": "2.0", "id": 1, "method": "initialize",
                   "params": {"processId": None, "rootUri": Path(cwd).as_uri(), "capabilities": {}}})
        assert self.answer(1, 120) is not None, "the server did not initialise"
        self.send({"jsonrpc": "2.0", "method": "initialized", "params": {}})

    def on_message(self, msg: dict):
        self.msgs.put(msg)                  # (seen: what answer() took, reset for each case)

    def cpu(self) -> float:
        with open(f"/proc/{self.proc.pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")

    def limit_cpu(self, seconds: float):
        """The kernel kills the server (SIGXCPU) once it has used `seconds` more CPU."""
        soft = int(self.cpu() + seconds) + 1
        resource.prlimit(self.proc.pid, resource.RLIMIT_CPU, (soft, resource.RLIM_INFINITY))

    def answer(self, i, timeout=WALL):
        end = time.time() + timeout
        while time.time() < end:
            try:
                m = self.msgs.get(timeout=0.05)
            except queue.Empty:
                if self.proc.poll() is not None:
                    return None
                continue
            self.seen.append(m)
            if m.get("id") == i and "method" not in m:
                return m
        return None

    def close(self):
        super().close(shutdown_id=1)


def run_case(srv: Server, case, cpu_per_case: float) -> list[str]:
    """Send one case; the problems seen (empty: the case passed)."""
    srv.seen = []
    srv.limit_cpu(cpu_per_case)
    err_before = len(srv.stderr)
    waits = []
    for msg, (how, arg) in case:
        msg = {"jsonrpc": "2.0", **msg}
        if msg.pop("id", None):
            srv.next_id += 1
            msg["id"] = srv.next_id
            waits.append((srv.next_id, msg["method"]))
        body = json.dumps(msg).encode("utf-8")
        try:
            if how == "junk":
                srv.write([b"garbage\r\n\r\n", b"\x00\xff" * 10, b"Content-Type: x\r\n\r\n"][arg])
            if how == "notjson":
                srv.write(frame(b"{not json}"))
            srv.write(frame(body, arg if how == "delta" else 0))
        except (BrokenPipeError, OSError):
            break
    problems = []
    for i, method in waits:
        a = srv.answer(i)
        if a is None:
            problems.append(f"no answer to {method} (a hang)" if srv.proc.poll() is None else
                            f"the server died ({srv.proc.returncode}) before answering {method}")
            break
        if a.get("error", {}).get("code") == -32603:
            problems.append(f"internal error on {method}: {a['error'].get('message', '')[:300]}")
    # notifications: wait for the debounced analysis to have run
    if srv.proc.poll() is None:
        srv.next_id += 1
        srv.send({"jsonrpc": "2.0", "id": srv.next_id, "method": "textDocument/documentSymbol",
                  "params": {"textDocument": {"uri": "file:///nonexistent/x.endo"}}})
        if any(m.get("method") == "textDocument/didChange" for m, _ in case):
            time.sleep(0.35)            # the debounced analysis runs inside the case
        if srv.answer(srv.next_id) is None:
            problems.append("no answer after the case's notifications (a hang or a death)")
    if srv.proc.poll() is not None:
        problems.append(f"the server exited with {srv.proc.returncode}")
    for m in srv.seen:
        if m.get("method") == "window/showMessage" and "Error in server" in m["params"].get("message", ""):
            problems.append(f"server error: {m['params']['message'][:300]}")
    new_err = "".join(srv.stderr[err_before:])
    if "Traceback" in new_err:
        problems.append("traceback on stderr: " + new_err[new_err.index("Traceback"):][:600])
    return problems


def run(n_cases: int, seed: int, per_server: int, cpu_per_case: float, out: Path,
        max_seconds: float | None = None) -> dict:
    tmp = tempfile.mkdtemp(prefix="endo-fuzz-lsp-")
    (Path(tmp) / "doc.endo").write_text(SEEDS[0])
    counts = {"cases": 0, "messages": 0, "requests": 0, "servers": 0}
    failures: list[dict] = []
    t0 = time.perf_counter()
    state = {"srv": None, "served": 0}

    def server() -> Server:
        if state["srv"] is None or state["served"] >= per_server or state["srv"].proc.poll() is not None:
            if state["srv"] is not None:
                state["srv"].close()
            state["srv"], state["served"] = Server(tmp), 0
            counts["servers"] += 1
        return state["srv"]

    cfg = dict(database=None, deadline=None, phases=[Phase.generate], derandomize=False,
               suppress_health_check=list(HealthCheck))
    chunk = 0
    stopped = False
    while counts["cases"] < n_cases:
        if max_seconds is not None and time.perf_counter() - t0 > max_seconds:
            print(f"stopping: the time limit of {max_seconds:.0f} s is reached", flush=True)
            stopped = True
            break

        @hseed(seed * 1_000_003 + chunk)
        @settings(max_examples=min(100, n_cases - counts["cases"]), **cfg)
        @given(cases(tmp))
        def body(case):
            srv = server()
            problems = run_case(srv, case, cpu_per_case)
            state["served"] += 1
            counts["cases"] += 1
            counts["messages"] += len(case)
            counts["requests"] += sum(1 for m, _ in case if m.get("id"))
            if problems:
                failures.append({"problems": problems, "case": case})
                srv.close()
                state["srv"] = None
            if counts["cases"] % 500 == 0 or os.environ.get("ENDO_FUZZ_VERBOSE"):
                out.write_text(json.dumps({"partial": True, **counts, "failures": len(failures),
                                           "examples": failures[:20]}, indent=2, default=str) + "\n")
                print(f"{counts['cases']} cases, {len(failures)} failing, {time.perf_counter() - t0:.0f} s",
                      flush=True)
        body()
        chunk += 1
    if state["srv"] is not None:
        state["srv"].close()
    import hypothesis
    result = {"done": not stopped, "requested": n_cases, "cases": counts["cases"], "messages": counts["messages"], "requests": counts["requests"],
              "servers": counts["servers"], "failures": len(failures), "examples": failures[:20],
              "cpu_per_case_s": cpu_per_case, "per_server": per_server, "seed": seed,
              "seconds": round(time.perf_counter() - t0, 1), "hypothesis": hypothesis.__version__,
              "python": platform.python_version(), "machine": f"{platform.machine()}, {os.cpu_count()} cores"}
    out.write_text(json.dumps(result, indent=2, default=str) + "\n")
    return result


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", type=int, default=10_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--per-server", type=int, default=250)
    ap.add_argument("--cpu-per-case", type=float, default=20.0)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "fuzz-lsp-result.json")
    ap.add_argument("--max-seconds", type=float, default=None, help="stop (and say so) after this long")
    a = ap.parse_args(argv)
    res = run(a.cases, a.seed, a.per_server, a.cpu_per_case, a.out, a.max_seconds)
    print(json.dumps({k: res[k] for k in ("cases", "messages", "requests", "servers", "failures", "seconds")}, indent=2))
    return 0 if res["failures"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
