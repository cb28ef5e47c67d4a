"""Structured fuzzing of the viewer's WebSocket messages (issue 22, item 6).

    python benchmarks/fuzz_viewer.py [--cases 10000] [--batches 5] [--seed S] [--cpu-seconds 300]

Messages are drawn with Hypothesis and sent over a real WebSocket to the viewer's aiohttp
application (``endocrine.lab.viewer.make_app``) serving a real replicate (the Chapter 4 sleep
model in ``ch4/octagon``); each batch of cases runs in its own child process whose CPU time
is limited by the operating system (``resource.setrlimit(RLIMIT_CPU)`` before it starts: an
alarm inside Python could be swallowed by the code under test), and whose wall time the
parent bounds too. Per case the oracle is:

- the message is answered, within 10 s, by exactly one ``ok`` (it was a valid command) or one
  ``error`` (``about: message``, saying why), frames in between being the replicate running;
- the socket stays open, and a ``pause`` sent after it is answered ``ok`` (the page is still
  served);
- nothing is logged with a traceback (aiohttp's and asyncio's loggers are watched), and the
  child exits 0, not killed by its CPU limit (a hang) or a crash.

What is drawn: JSON objects with a ``cmd`` (the five commands, other strings, other types)
and fields (the right ones, unknown ones) whose values are any JSON: null, booleans, integers
(up to 10^30), floats with NaN and the infinities written as JSON does not allow (``NaN``,
``Infinity``, ``1e400``), strings, nested arrays and objects; valid commands with one byte
mutated; arbitrary text; deep nesting (up to 30,000 levels); binary frames; and messages around
and over the viewer's 64 KiB limit (65,500 bytes to 1 MiB, text and binary). The figures go
to ``benchmarks/fuzz-viewer-result.json`` and ``docs/fuzzing.md`` ("Viewer").
"""
from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MODEL = ROOT / "models" / "ch4" / "sleep.endo"
CMDS = ["play", "pause", "step", "speed", "select"]


# ---- the child: one batch ----------------------------------------------------------------------
def child(cases: int, seed: int) -> dict:
    import asyncio

    import aiohttp
    from aiohttp.test_utils import TestServer
    from hypothesis import HealthCheck, given, settings
    from hypothesis import seed as hseed
    from hypothesis import strategies as st

    import endocrine
    from endocrine.sim.runner import Simulation
    from endocrine.sim.scenario import load
    from endocrine.lab.viewer import make_app

    tracebacks = []

    class Watch(logging.Handler):
        def emit(self, record):
            if record.exc_info or record.levelno >= logging.ERROR:
                tracebacks.append(self.format(record)[-2000:])
    logging.getLogger().addHandler(Watch())
    logging.getLogger().setLevel(logging.WARNING)

    ctl = endocrine.compile_model(MODEL, checked=True)
    sc = load("ch4/octagon")
    app = make_app(lambda: Simulation(ctl, sc, ticks=100_000), seed=1)
    loop = asyncio.new_event_loop()
    asyncio.set_event_loop(loop)
    loop.set_exception_handler(lambda lp, ctx: tracebacks.append(repr(ctx)[-2000:]))
    server = TestServer(app, host="127.0.0.1", port=0)
    loop.run_until_complete(server.start_server())

    async def new_session():
        return aiohttp.ClientSession()
    session = loop.run_until_complete(new_session())
    ws = None
    counts = {"cases": 0, "ok": 0, "error": 0, "hang": 0, "closed": 0, "unexpected": 0}
    failures = []

    async def connect():
        w = await session.ws_connect(server.make_url("/ws"), max_msg_size=0)
        while json.loads((await w.receive(timeout=60)).data)["type"] != "frame":
            pass
        return w

    async def answer(w):
        """The next ok or error (frames and histories skipped); None on timeout or close."""
        deadline = time.monotonic() + 10
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                return "hang"
            try:
                msg = await w.receive(timeout=left)
            except asyncio.TimeoutError:
                return "hang"
            if msg.type != aiohttp.WSMsgType.TEXT:
                return "closed"
            m = json.loads(msg.data)
            if m["type"] in ("ok", "error"):
                return m

    async def one(payload):
        nonlocal ws
        if ws is None or ws.closed:
            ws = await connect()
        if isinstance(payload, bytes):
            await ws.send_bytes(payload)
        else:
            await ws.send_str(payload)
        got = await answer(ws)
        probe = None
        if isinstance(got, dict):
            await ws.send_str('{"cmd": "pause"}')
            probe = await answer(ws)
        return got, probe

    # -- strategies --
    numbers = st.one_of(st.integers(-10 ** 30, 10 ** 30), st.integers(-3, 40),
                        st.floats(allow_nan=True, allow_infinity=True),
                        st.sampled_from([0.5, 1.0, 2.0, 1e308, -0.0, 5e-324]))
    scalars = st.one_of(st.none(), st.booleans(), numbers, st.text(max_size=20))
    values = st.recursive(scalars, lambda c: st.one_of(st.lists(c, max_size=4),
                                                       st.dictionaries(st.text(max_size=6), c, max_size=4)),
                          max_leaves=10)
    keys = st.one_of(st.sampled_from(["value", "robot", "cmd", "x", "", "Value"]), st.text(max_size=8))
    objects = st.builds(lambda cmd, fields: json.dumps({"cmd": cmd, **fields}, allow_nan=True),
                        st.one_of(st.sampled_from(CMDS), st.text(max_size=8), values),
                        st.dictionaries(keys, values, max_size=3))
    good = st.one_of(st.sampled_from(['{"cmd": "play"}', '{"cmd": "pause"}', '{"cmd": "step"}']),
                     st.builds(lambda v: json.dumps({"cmd": "speed", "value": v}), st.integers(-2, 1002)),
                     st.builds(lambda v: json.dumps({"cmd": "select", "robot": v}),
                               st.one_of(st.none(), st.integers(-2, 12))))

    def mutate(text, pos, ch):
        pos %= len(text) + 1
        return text[:pos] + ch + text[pos + 1:]
    mutants = st.builds(mutate, good, st.integers(0, 60),
                        st.sampled_from(list('{}[]",:0 ') + ["NaN", "Infinity", "-Infinity", "1e999", "\x00", "\\ud800"]))
    deep = st.builds(lambda k, n: "[" * n + "]" * n if k else '{"cmd": ' + "[" * n + "]" * n + "}",
                     st.booleans(), st.sampled_from([10, 100, 1000, 5000, 30000]))
    raw = st.one_of(st.text(max_size=60), st.binary(max_size=40))
    # around the viewer's 64 KiB limit (refused with an error over it, the socket kept) and up to 1 MiB
    big = st.builds(lambda n, kind: ('{"cmd": "play", "x": "' + "a" * n + '"}') if kind == 0 else
                    (" " * n + '{"cmd": "step"}') if kind == 1 else b"\x00" * n,
                    st.sampled_from([65_500, 65_520, 65_536, 65_537, 70_000, 200_000, 1 << 20]), st.integers(0, 2))
    messages = st.one_of(objects, objects, good, mutants, mutants, deep, raw, big)

    @hseed(seed)
    @settings(max_examples=cases, deadline=None, database=None, derandomize=False,
              suppress_health_check=list(HealthCheck))
    @given(messages)
    def case(payload):
        counts["cases"] += 1
        try:
            got, probe = loop.run_until_complete(one(payload))
        except Exception as e:                          # the client's side: the socket went away
            got, probe = "closed", None
            failures.append({"payload": repr(payload)[:300], "what": f"{type(e).__name__}: {e}"[:300]})
        if got in ("hang", "closed"):
            counts[got] += 1
            failures.append({"payload": repr(payload)[:300], "what": got})
            return
        kind = got["type"]
        counts[kind] += 1
        if kind == "error" and not (got.get("about") == "message" and got["message"].startswith("message refused: ")):
            counts["unexpected"] += 1
            failures.append({"payload": repr(payload)[:300], "what": got["message"][:300]})
        if not (isinstance(probe, dict) and probe["type"] == "ok" and probe["cmd"] == "pause"):
            counts["hang" if probe == "hang" else "closed"] += 1
            failures.append({"payload": repr(payload)[:300], "what": f"the pause after it got {probe!r}"[:300]})

    t0 = time.perf_counter()
    case()
    seconds = time.perf_counter() - t0
    if ws is not None:
        loop.run_until_complete(ws.close())
    loop.run_until_complete(session.close())
    loop.run_until_complete(server.close())
    return {**counts, "tracebacks": len(tracebacks), "traceback_samples": tracebacks[:3],
            "failures": failures[:20], "seconds": round(seconds, 1)}


# ---- the parent: batches under an OS CPU limit ---------------------------------------------------
def run_batch(cases: int, seed: int, cpu_seconds: int) -> dict:
    def limit():
        resource.setrlimit(resource.RLIMIT_CPU, (cpu_seconds, cpu_seconds + 5))
    t0 = time.perf_counter()
    try:
        p = subprocess.run([sys.executable, __file__, "--child", "--cases", str(cases), "--seed", str(seed)],
                           capture_output=True, text=True, preexec_fn=limit, timeout=cpu_seconds * 6)
    except subprocess.TimeoutExpired:
        return {"seed": seed, "cases": 0, "hang": 1, "what": f"no end after {cpu_seconds * 6} s of wall time"}
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        why = "killed by its CPU limit (a hang)" if p.returncode in (-24, -9) else f"exit {p.returncode}"
        return {"seed": seed, "cases": 0, "hang": int(p.returncode in (-24, -9)), "crash": 1, "what": why,
                "stderr": p.stderr[-3000:], "wall_s": round(wall, 1)}
    out = json.loads(p.stdout.strip().splitlines()[-1])
    out.update(seed=seed, wall_s=round(wall, 1), stderr_traceback="Traceback" in p.stderr)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", type=int, default=10_000)
    ap.add_argument("--batches", type=int, default=5)
    ap.add_argument("--seed", type=int, default=22)
    ap.add_argument("--cpu-seconds", type=int, default=300, help="RLIMIT_CPU of each batch's process")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "fuzz-viewer-result.json")
    a = ap.parse_args(argv)
    if a.child:
        print(json.dumps(child(a.cases, a.seed)))
        return
    per = -(-a.cases // a.batches)
    rows = []
    for b in range(a.batches):
        r = run_batch(per, a.seed * 1000 + b, a.cpu_seconds)
        rows.append(r)
        print(f"batch {b}: {r.get('cases', 0)} cases, ok {r.get('ok', 0)}, refused {r.get('error', 0)}, "
              f"hangs {r.get('hang', 0)}, closed {r.get('closed', 0)}, tracebacks {r.get('tracebacks', 0)}, "
              f"{r.get('seconds', '?')} s {r.get('what', '')}", flush=True)
    total = {k: sum(r.get(k, 0) for r in rows) for k in
             ("cases", "ok", "error", "hang", "closed", "unexpected", "tracebacks", "crash")}
    total["stderr_tracebacks"] = sum(bool(r.get("stderr_traceback")) for r in rows)
    import hypothesis
    result = {"commit": _commit(), "python": platform.python_version(), "hypothesis": hypothesis.__version__,
              "cpu_seconds_per_batch": a.cpu_seconds, "seed": a.seed, "total": total, "batches": rows}
    a.out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(total))
    sys.exit(0 if total["hang"] == total["closed"] == total["tracebacks"] == total["unexpected"] ==
             total.get("crash", 0) == total["stderr_tracebacks"] == 0 and total["cases"] >= a.cases else 1)


def _commit() -> str:
    try:
        return subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True).stdout.strip()
    except OSError:
        return "?"


if __name__ == "__main__":
    main()
