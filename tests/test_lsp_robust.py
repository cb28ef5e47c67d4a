"""The language server against a client that frames badly, positions out of range, bursts of
edits and half-typed text: a real `python -m endocrine lsp` subprocess over stdio, bytes
written by hand."""
from __future__ import annotations

import queue
import time
from pathlib import Path

import pytest

pytest.importorskip("pygls", reason="the language server needs the 'lsp' extra (pygls)")

from endocrine.lang.lsp import Workspace, completion_context  # noqa: E402
from lsp_client import LspProcess  # noqa: E402

TIMEOUT = 60
ROOT = Path(__file__).resolve().parents[1]


class Raw(LspProcess):
    """A client that writes bytes as given and reads the server's messages."""

    def wait(self, pred, timeout=TIMEOUT) -> dict:
        end = time.time() + timeout
        while time.time() < end:
            try:
                m = self.msgs.get(timeout=max(0.01, end - time.time()))
            except queue.Empty:
                break
            if pred(m):
                return m
        raise AssertionError(f"no such message; stderr: {''.join(self.stderr)[-2000:]}")

    def answer(self, i: int) -> dict:
        return self.wait(lambda m: m.get("id") == i and "method" not in m)

    def collect(self, seconds: float) -> list[dict]:
        out, end = [], time.time() + seconds
        while time.time() < end:
            try:
                out.append(self.msgs.get(timeout=0.05))
            except queue.Empty:
                pass
        return out


MODEL = """model m host foraging
input avoiding: bool
param gain = 0.2
hormone stress in 0..250 {
    decay 0.99
    stimulus gain * avoiding
}
states { search: random_walk, rest: idle }
initial search
search -> rest when stress > 100
rest -> search when stress < 10
"""


@pytest.fixture()
def raw(tmp_path):
    c = Raw(tmp_path)
    c.root = tmp_path
    c.send({"jsonrpc": "2.0", "id": 1, "method": "initialize",
            "params": {"processId": None, "rootUri": tmp_path.as_uri(), "capabilities": {}}})
    c.answer(1)
    c.send({"jsonrpc": "2.0", "method": "initialized", "params": {}})
    yield c
    c.close()


def hover(i, u, line, ch):
    return {"jsonrpc": "2.0", "id": i, "method": "textDocument/hover",
            "params": {"textDocument": {"uri": u}, "position": {"line": line, "character": ch}}}


def open_model(c: Raw, text: str = MODEL, name: str = "m.endo") -> str:
    p = c.root / name
    p.write_text(text)
    u = p.as_uri()
    c.send({"jsonrpc": "2.0", "method": "textDocument/didOpen",
            "params": {"textDocument": {"uri": u, "languageId": "endo", "version": 1, "text": text}}})
    c.wait(lambda m: m.get("method") == "textDocument/publishDiagnostics" and m["params"]["uri"] == u)
    return u


@pytest.mark.parametrize("delta", [-7, -40, 5, 300])
def test_a_wrong_content_length_loses_no_message(raw, delta):
    """Too small or too large: both requests are answered, and the editor is told (stderr and
    window/logMessage) what was wrong."""
    u = open_model(raw)
    raw.send(hover(10, u, 3, 10), delta=delta)
    raw.send(hover(11, u, 5, 14))
    a, b = raw.answer(10), raw.answer(11)
    assert "stress" in a["result"]["contents"]["value"] and "gain" in b["result"]["contents"]["value"]
    notes = [m["params"]["message"] for m in raw.seen if m.get("method") == "window/logMessage"]
    assert any("Content-Length was" in n and "read as sent" in n for n in notes), notes
    time.sleep(0.2)
    assert any("bad framing: Content-Length was" in line for line in raw.stderr)
    assert raw.proc.poll() is None


def test_a_too_large_content_length_on_the_last_message_is_still_answered(raw):
    """The client waits for the answer and sends nothing more: the message ends where its JSON
    ends, so the server does not wait for bytes that never come."""
    u = open_model(raw)
    raw.send(hover(12, u, 3, 10), delta=1000)
    assert "stress" in raw.answer(12)["result"]["contents"]["value"]


def test_junk_and_bodies_that_are_not_json_are_skipped(raw):
    u = open_model(raw)
    raw.write(b"this is not a header\r\n\r\n")
    raw.write(b"Content-Length: 9\r\n\r\nnot json!")
    raw.write(b'Content-Length: 8\r\n\r\n{"a" 1}')          # balanced, but not JSON
    raw.write(b'Content-Length: 12\r\n\r\n{"a": [1, 2}')    # not balanced: broken off at the next header
    raw.send(hover(13, u, 3, 10))
    assert "stress" in raw.answer(13)["result"]["contents"]["value"]
    assert any(m.get("id") is None and m.get("error", {}).get("code") == -32700 for m in raw.seen)
    time.sleep(0.2)
    assert any("bytes skipped up to the next header" in line for line in raw.stderr)
    assert raw.proc.poll() is None


def test_a_stream_closed_in_the_middle_of_a_message_ends_the_server_with_a_log_line(tmp_path):
    c = Raw(tmp_path)
    try:
        c.write(b'Content-Length: 500\r\n\r\n{"jsonrpc": "2.0", "id": 1, "meth')
        c.proc.stdin.close()
        assert c.proc.wait(timeout=TIMEOUT) == 0
        time.sleep(0.2)
        assert any("closed the stream in the middle of a message" in line for line in c.stderr)
        assert not any("Traceback" in line for line in c.stderr)
    finally:
        if c.proc.poll() is None:
            c.proc.kill()


METHODS = ["textDocument/hover", "textDocument/definition", "textDocument/completion", "textDocument/references",
           "textDocument/rename", "textDocument/signatureHelp", "textDocument/prepareRename"]


def test_out_of_range_positions_get_invalid_params(raw):
    """-1 and 2^31 (outside the protocol's uinteger) in every request that takes a position."""
    u = open_model(raw)
    i = 100
    for method in METHODS:
        for line, ch in [(-1, 0), (0, -1), (2 ** 31, 0), (0, 2 ** 31), (-1, -1)]:
            params = {"textDocument": {"uri": u}, "position": {"line": line, "character": ch}}
            if method == "textDocument/references":
                params["context"] = {"includeDeclaration": True}
            if method == "textDocument/rename":
                params["newName"] = "x"
            i += 1
            raw.send({"jsonrpc": "2.0", "id": i, "method": method, "params": params})
            r = raw.answer(i)
            assert r["error"]["code"] == -32602 and "invalid parameters" in r["error"]["message"], (method, line, ch, r)
    raw.send(hover(21, u, 3, 10))                 # and the server goes on
    assert "stress" in raw.answer(21)["result"]["contents"]["value"]


def test_the_largest_position_is_in_range(raw):
    u = open_model(raw)
    raw.send(hover(22, u, 2 ** 31 - 1, 2 ** 31 - 1))
    assert raw.answer(22).get("result") is None


def test_a_request_about_a_named_pipe_or_a_device_is_answered(raw):
    """A request about a file that is not open reads it from disk: a named pipe that nobody
    writes to made that read wait forever (the server never answered again), and /dev/zero
    never ends. Neither is a model file: they are read as empty."""
    import os
    pipe = raw.root / "pipe.endo"
    os.mkfifo(pipe)
    for i, u in enumerate([pipe.as_uri(), "file:///dev/zero"], 40):
        for k, method in enumerate(METHODS[:3]):
            raw.send({"jsonrpc": "2.0", "id": i * 10 + k, "method": method,
                      "params": {"textDocument": {"uri": u}, "position": {"line": 0, "character": 0}}})
            r = raw.answer(i * 10 + k)
            assert "error" not in r or r["error"]["code"] != -32603, (u, method, r)
    u = open_model(raw)
    raw.send(hover(49, u, 3, 10))                 # and the server goes on
    assert "stress" in raw.answer(49)["result"]["contents"]["value"]


def test_a_burst_of_edits_gives_one_analysis(raw):
    u = open_model(raw)
    raw.collect(0.5)
    for v in range(2, 12):                         # ten edits, as fast as the pipe takes them
        text = MODEL.replace("stress > 100", f"stress > {100 + v}").replace("gain * avoiding", f"gain * avoidng{v}")
        raw.send({"jsonrpc": "2.0", "method": "textDocument/didChange",
                  "params": {"textDocument": {"uri": u, "version": v}, "contentChanges": [{"text": text}]}})
    got = raw.collect(3.0)
    published = [m for m in got if m.get("method") == "textDocument/publishDiagnostics"]
    analyses = [m for m in got if m.get("method") == "window/logMessage" and "analysed" in m["params"]["message"]]
    assert len(published) == 1 and len(analyses) == 1
    undefined = [d["message"] for d in published[0]["params"]["diagnostics"] if d["code"] == "E104"]
    assert len(undefined) == 1 and "avoidng11" in undefined[0]      # the last edit's text


def test_references_and_rename_refuse_while_a_syntax_error_hides_an_occurrence(raw):
    broken = MODEL.replace("rest -> search when stress < 10", "rest -> search when stress < ")
    u = open_model(raw, broken)
    at = {"line": 3, "character": 10}               # 'stress' where it is defined
    raw.send({"jsonrpc": "2.0", "id": 30, "method": "textDocument/rename",
              "params": {"textDocument": {"uri": u}, "position": at, "newName": "strain"}})
    r = raw.answer(30)
    assert "error" in r and "syntax error hides" in r["error"]["message"] and "m.endo:11" in r["error"]["message"]
    raw.send({"jsonrpc": "2.0", "id": 31, "method": "textDocument/references",
              "params": {"textDocument": {"uri": u}, "position": at, "context": {"includeDeclaration": True}}})
    r = raw.answer(31)
    assert "error" in r and "syntax error hides" in r["error"]["message"]
    # a name the broken line does not mention renames as before
    raw.send({"jsonrpc": "2.0", "id": 32, "method": "textDocument/rename",
              "params": {"textDocument": {"uri": u}, "position": {"line": 2, "character": 7}, "newName": "weight"}})
    edits = raw.answer(32)["result"]["changes"][u]
    assert len(edits) == 2 and all(e["newText"] == "weight" for e in edits)


# ---- completion by context (the Workspace, without the protocol) ----------------------------
SLEEP = (ROOT / "models" / "ch4" / "sleep.endo").read_text()


def complete(tmp_path, text: str, needle: str, nth: int = 0) -> dict:
    p = tmp_path / "c.endo"
    p.write_text(text)
    ws = Workspace([str(tmp_path)])
    ws.open(str(p), text)
    i = -1
    for _ in range(nth + 1):
        i = text.index(needle, i + 1)
    i += len(needle)
    line = text.count("\n", 0, i) + 1
    col = i - (text.rfind("\n", 0, i) + 1) + 1
    return {it["label"]: it for it in ws.completions(str(p), line, col)}


def test_after_input_only_the_hosts_inputs(tmp_path):
    text = SLEEP.replace("input at_nest: bool\n", "input at_nest: bool\ninput \n", 1)
    items = complete(tmp_path, text, "input \n")
    assert items and all(it["kind"] == "input" for it in items.values())
    assert "holding" not in items and "at_nest" not in items            # declared already
    assert set(items) and not {"relevance", "model", "hormone", "if"} & set(items)
    items = complete(tmp_path, text.replace("input \n", "input ca\n"), "input ca")
    assert all(it["kind"] == "input" for it in items.values())


def test_in_a_guard_only_what_an_expression_holds(tmp_path):
    text = SLEEP.replace("search   -> retreat  when avoidance > hunger", "search   -> retreat  when avoidance > hunger and ")
    items = complete(tmp_path, text, "hunger and ")
    assert {"hunger", "avoidance", "gamma_A", "item_visible", "relevance", "not", "true"} <= set(items)
    assert not {"model", "import", "param", "hormone", "states", "initial", "when"} & set(items)
    assert not {"search", "rest", "random_walk", "go_home"} & set(items)        # states and behaviours
    after = complete(tmp_path, SLEEP, "when avoidance ")
    assert {"and", "or"} <= set(after) and not {"model", "import", "hunger"} & set(after)


@pytest.mark.parametrize("text, want", [
    ("model m host foraging\ninput ", "input"),
    ("model m host foraging\ninput a: ", "type"),
    ("model m host foraging\na -> ", "state"),
    ("model m host foraging\na -> b ", "when"),
    ("model m host foraging\na -> b when ", "operand"),
    ("model m host foraging\na -> b when x\n", "item"),
    ("model m host foraging\nlet x = max(a, ", "operand-in-call"),
    ("model m host foraging\nlet y = in_state(", "state"),
    ("model m host foraging\nhormone h in 0..1 {\n    ", "clause"),
    ("model m host foraging\nstates { s: ", "behaviour"),
    ("model m host foraging\nlet x = 1 # a comm", "none"),
    ('model m host foraging\nlet x = 1 "a do', "none"),
    ("model m host foraging\nparam ", "none"),
    ("", "header"),
])
def test_completion_context(text, want):
    assert completion_context(text, len(text)) == want
