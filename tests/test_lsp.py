"""The language server, driven over its protocol: `python -m endocrine lsp` as a subprocess,
JSON-RPC over stdio (initialize, didOpen, didChange, hover, definition, references,
completion, rename, symbols, formatting), exactly as an editor talks to it."""
from __future__ import annotations

import os
import queue
import subprocess
import sys
import threading
from pathlib import Path

import pytest

pytest.importorskip("pygls", reason="the language server needs the 'lsp' extra (pygls)")

from endocrine.lang.builtins import BUILTINS  # noqa: E402
from endocrine.lang.resolve import FUNCTIONS  # noqa: E402
from lsp_client import LspProcess  # noqa: E402

TIMEOUT = 60


def uri(p: Path) -> str:
    return p.resolve().as_uri()


class Client(LspProcess):
    """A minimal LSP client: requests with ids (answered in :attr:`responses`), the server's own
    requests answered, notifications kept."""

    def __init__(self, root: Path):
        self.next_id = 0
        self.responses: dict[int, dict] = {}
        self.notes: "queue.Queue[dict]" = queue.Queue()
        self.cond = threading.Condition()
        super().__init__(root)

    def on_message(self, msg: dict):
        if "id" in msg and "method" in msg:        # a request from the server: answer it
            self.send({"jsonrpc": "2.0", "id": msg["id"], "result": None})
        elif "id" in msg:
            with self.cond:
                self.responses[msg["id"]] = msg
                self.cond.notify_all()
        else:
            self.notes.put(msg)

    def request(self, method: str, params) -> dict:
        self.next_id += 1
        i = self.next_id
        self.send({"jsonrpc": "2.0", "id": i, "method": method, "params": params})
        with self.cond:
            ok = self.cond.wait_for(lambda: i in self.responses, timeout=TIMEOUT)
        assert ok, f"no answer to {method}; server stderr: {''.join(self.stderr)[-4000:]}"
        return self.responses.pop(i)

    def result(self, method: str, params):
        r = self.request(method, params)
        assert "error" not in r, r
        return r["result"]

    def notify(self, method: str, params):
        self.send({"jsonrpc": "2.0", "method": method, "params": params})

    def diagnostics(self, doc_uri: str) -> list[dict]:
        """The next diagnostics published for a document."""
        while True:
            msg = self.notes.get(timeout=TIMEOUT)
            if msg.get("method") == "textDocument/publishDiagnostics" and msg["params"]["uri"] == doc_uri:
                return msg["params"]["diagnostics"]

    def drain(self):
        while not self.notes.empty():
            self.notes.get_nowait()

    def close(self):
        try:
            self.request("shutdown", None)
            self.notify("exit", None)
            self.proc.wait(timeout=10)
        finally:
            super().close()


PART = """model part host foraging
input avoiding: bool      "A: avoiding"
param gamma = 0.2 in 0..1 "weight of avoiding"
hormone stress in 0..250 "how much it had to avoid" {
    decay 0.999
    stimulus gamma * avoiding
}
states { search: random_walk, rest: idle }
initial search
search -> rest when stress > 100
rest -> search when stress < 10
"""

MAIN = """model main host foraging
import "part.endo"
input at_nest: bool
hormone calm in 0..250 {
    decay 0.99
    stimulus 0.5 * at_nest
}
override rest -> search when stress < calm
output speed = 10 + stress
"""


@pytest.fixture(scope="module")
def lsp_process(tmp_path_factory):
    """One server for the module (starting one takes a second or two); each test works in a
    folder of its own under the workspace root."""
    root = tmp_path_factory.mktemp("ws")
    c = Client(root)
    c.workspace = root
    init = c.result("initialize", {"processId": os.getpid(), "rootUri": uri(root),
                                   "workspaceFolders": [{"uri": uri(root), "name": "t"}],
                                   "capabilities": {}})
    c.notify("initialized", {})
    c.caps = init["capabilities"]
    yield c
    c.close()


@pytest.fixture()
def server(lsp_process, request):
    c = lsp_process
    c.tests = getattr(c, "tests", 0) + 1
    folder = c.workspace / f"t{c.tests}"
    folder.mkdir()
    (folder / "part.endo").write_text(PART)
    (folder / "main.endo").write_text(MAIN)
    c.root = folder
    c.drain()
    yield c
    c.drain()


def pos(text: str, needle: str, nth: int = 0, offset: int = 0) -> dict:
    """The protocol position of the nth occurrence of needle (plus offset characters)."""
    i = -1
    for _ in range(nth + 1):
        i = text.index(needle, i + 1)
    line = text.count("\n", 0, i)
    return {"line": line, "character": i - (text.rfind("\n", 0, i) + 1) + offset}


def open_doc(c: Client, path: Path, text: str | None = None) -> str:
    u = uri(path)
    c.notify("textDocument/didOpen", {"textDocument": {"uri": u, "languageId": "endo", "version": 1,
                                                       "text": text if text is not None else path.read_text()}})
    return u


def test_capabilities(server):
    caps = server.caps
    for k in ("hoverProvider", "definitionProvider", "referencesProvider", "completionProvider",
              "renameProvider", "documentSymbolProvider", "documentFormattingProvider",
              "signatureHelpProvider"):
        assert caps.get(k), k


def test_diagnostics_as_you_type(server):
    u = open_doc(server, server.root / "main.endo")
    assert server.diagnostics(u) == []
    # a half-typed file: two syntax errors, and a semantic error in the rest still reported
    broken = MAIN.replace("decay 0.99", "decay 0.99 *") + "let x = calm + stres\nlet y = (1\n"
    server.notify("textDocument/didChange", {"textDocument": {"uri": u, "version": 2},
                                             "contentChanges": [{"text": broken}]})
    diags = server.diagnostics(u)
    got = [(d["code"], d["range"]["start"]["line"]) for d in diags]
    assert ("E001", 5) in got                 # 'stimulus' after 'decay 0.99 *'
    assert ("E104", 9) in got                 # undefined 'stres', with the check's hint
    assert ("E003", 10) in got                # the unclosed '(' at the end of the file
    undefined = next(d for d in diags if d["code"] == "E104")
    assert "did you mean 'stress'?" in undefined["message"]
    assert undefined["range"] == {"start": {"line": 9, "character": 15}, "end": {"line": 9, "character": 20}}
    assert all(d["source"] == "endocrine" and d["severity"] == 1 for d in diags)
    # an incremental edit that fixes the last line
    server.notify("textDocument/didChange", {"textDocument": {"uri": u, "version": 3}, "contentChanges": [
        {"range": {"start": {"line": 10, "character": 8}, "end": {"line": 10, "character": 10}},
         "text": "1"}]})
    got = [(d["code"], d["range"]["start"]["line"]) for d in server.diagnostics(u)]
    assert ("E003", 10) not in got and ("E104", 9) in got


def test_diagnostics_of_an_import_on_its_import_line(server):
    (server.root / "part.endo").write_text(PART.replace("gamma * avoiding", "gamma * avoidng"))
    u = open_doc(server, server.root / "main.endo")
    diags = server.diagnostics(u)
    (d,) = [d for d in diags if d["code"] == "E104"]
    assert d["range"]["start"]["line"] == 1 and "part.endo:6" in d["message"] and "avoidng" in d["message"]


def test_hover(server):
    part = server.root / "part.endo"
    u = open_doc(server, server.root / "main.endo")
    server.diagnostics(u)
    # a hormone read in main.endo, defined in part.endo: the static analysis
    h = server.result("textDocument/hover", {"textDocument": {"uri": u}, "position": pos(MAIN, "stress")})
    md = h["contents"]["value"]
    assert "**hormone** `stress`" in md and "how much it had to avoid" in md
    assert "| settling point | 0 |" in md
    assert "| relevance window | 5518.7 ticks |" in md         # ln(1/250)/ln(0.999)
    assert "| reachable range | 0..200 |" in md                # 0.2 / (1 - 0.999)
    assert "| saturates | no |" in md
    pu = open_doc(server, part)
    # an input: what the host profile says
    h = server.result("textDocument/hover", {"textDocument": {"uri": pu}, "position": pos(PART, "* avoiding", offset=2)})
    md = h["contents"]["value"]
    assert "**input** `avoiding`" in md and "host `foraging`: type `bool`" in md and "meaning: the robot is avoiding" in md
    # a parameter: its value and doc
    h = server.result("textDocument/hover", {"textDocument": {"uri": pu}, "position": pos(PART, "gamma", 1)})
    md = h["contents"]["value"]
    assert "**parameter** `gamma`" in md and "weight of avoiding" in md and "(value 0.2)" in md
    # a builtin
    text = MAIN.replace("decay 0.99", "decay relevance(100, sat=250)")
    server.notify("textDocument/didChange", {"textDocument": {"uri": u, "version": 2},
                                             "contentChanges": [{"text": text}]})
    h = server.result("textDocument/hover", {"textDocument": {"uri": u}, "position": pos(text, "relevance")})
    assert h["contents"]["value"] == f"```endo\nrelevance(n, sat, fin=1)\n```\n{BUILTINS['relevance'].doc}"   # the table's
    # an input whose type differs from nothing: a float input with unit and range
    text2 = "model q host foraging\ninput speed_now: float\nlet v = speed_now\n"
    qu = open_doc(server, server.root / "q.endo", text2)
    h = server.result("textDocument/hover", {"textDocument": {"uri": qu}, "position": pos(text2, "speed_now", 1)})
    assert "unit cm/s, range 0..60" in h["contents"]["value"]


def test_definition_and_references_across_imports_and_overrides(server):
    u = open_doc(server, server.root / "main.endo")
    pu = uri(server.root / "part.endo")
    defs = server.result("textDocument/definition", {"textDocument": {"uri": u}, "position": pos(MAIN, "stress")})
    assert [(d["uri"], d["range"]["start"]) for d in defs] == [(pu, {"line": 3, "character": 8})]
    # a state: the override in main.endo and the transition it overrides in part.endo are one symbol
    refs = server.result("textDocument/references", {"textDocument": {"uri": u}, "position": pos(MAIN, "rest ->"),
                                                      "context": {"includeDeclaration": True}})
    where = sorted((Path(r["uri"]).name, r["range"]["start"]["line"]) for r in refs)
    assert where == [("main.endo", 7), ("part.endo", 7), ("part.endo", 9), ("part.endo", 10)]
    refs = server.result("textDocument/references", {"textDocument": {"uri": pu},
                                                     "position": pos(PART, "stress"),
                                                     "context": {"includeDeclaration": False}})
    where = sorted((Path(r["uri"]).name, r["range"]["start"]["line"]) for r in refs)
    assert where == [("main.endo", 7), ("main.endo", 8), ("part.endo", 9), ("part.endo", 10)]
    # an import line goes to the file
    defs = server.result("textDocument/definition", {"textDocument": {"uri": u}, "position": pos(MAIN, "part.endo")})
    assert defs[0]["uri"] == pu


def test_completion(server):
    text = MAIN + "let z = st"
    u = open_doc(server, server.root / "main.endo", text)
    server.diagnostics(u)
    end = pos(text, "let z = st", offset=len("let z = st"))
    res = server.result("textDocument/completion", {"textDocument": {"uri": u}, "position": end})
    items = {i["label"]: i for i in res["items"]}
    assert "stress" in items and "calm" in items and "gamma" in items        # names, imported ones too
    assert "delivered" in items and "host input: bool" in items["delivered"]["detail"]   # from the profile
    assert "if" in items and items["if"]["kind"] == 14                        # words of an expression
    # an expression holds values: no states, behaviours or words that start a definition
    assert not {"search", "go_home", "model", "import", "hormone", "when"} & set(items)
    for f in FUNCTIONS:                                                        # builtins with signatures
        assert f in items and "(" in items[f]["detail"], f
    assert items["weight_for"]["detail"] == "weight_for(sat, decay, max_stimulus)"
    for f, b in BUILTINS.items():                                              # signature and doc from the table
        assert items[f]["detail"] == b.signature and b.doc in str(items[f].get("documentation")), f
    # after 'input ', the host's inputs not yet declared, with their type
    text = MAIN + "input "
    server.notify("textDocument/didChange", {"textDocument": {"uri": u, "version": 2}, "contentChanges": [{"text": text}]})
    res = server.result("textDocument/completion", {"textDocument": {"uri": u},
                                                    "position": pos(text, "input ", 1, offset=6)})
    items = {i["label"]: i for i in res["items"]}
    assert items["delivered"]["insertText"] == "delivered: bool" and "at_nest" not in items
    # in a states block, behaviours
    text = MAIN + "states { wander: "
    server.notify("textDocument/didChange", {"textDocument": {"uri": u, "version": 3}, "contentChanges": [{"text": text}]})
    res = server.result("textDocument/completion", {"textDocument": {"uri": u},
                                                    "position": pos(text, "wander: ", offset=8)})
    labels = {i["label"] for i in res["items"]}
    assert {"random_walk", "go_home", "idle"} <= labels and "stress" not in labels
    # at the start of a line, the words that start a definition and the states (transitions)
    text = MAIN + "\n"
    server.notify("textDocument/didChange", {"textDocument": {"uri": u, "version": 4}, "contentChanges": [{"text": text}]})
    res = server.result("textDocument/completion", {"textDocument": {"uri": u},
                                                    "position": {"line": text.count("\n"), "character": 0}})
    items = {i["label"]: i for i in res["items"]}
    assert {"hormone", "param", "states", "import"} <= set(items) and items["search"]["detail"] == "state: random_walk"
    assert "stress" not in items and "relevance" not in items


def test_signature_help(server):
    text = MAIN + "let r = relevance(100, "
    u = open_doc(server, server.root / "main.endo", text)
    at = pos(text, "relevance(100, ", offset=len("relevance(100, "))
    h = server.result("textDocument/signatureHelp", {"textDocument": {"uri": u}, "position": at})
    assert h["signatures"][0]["label"] == "relevance(n, sat, fin=1)"
    assert [p["label"] for p in h["signatures"][0]["parameters"]] == ["n", "sat", "fin=1"]
    assert h["activeParameter"] == 1
    at = pos(text, "calm", offset=2)
    assert server.result("textDocument/signatureHelp", {"textDocument": {"uri": u}, "position": at}) is None


def test_rename_across_files(server):
    u = open_doc(server, server.root / "main.endo")
    pu = uri(server.root / "part.endo")
    edit = server.result("textDocument/rename", {"textDocument": {"uri": u}, "position": pos(MAIN, "stress"),
                                                 "newName": "strain"})
    changes = edit["changes"]
    assert sorted(changes) == sorted([u, pu])
    assert sorted(e["range"]["start"]["line"] for e in changes[u]) == [7, 8]
    assert sorted(e["range"]["start"]["line"] for e in changes[pu]) == [3, 9, 10]
    assert all(e["newText"] == "strain" for es in changes.values() for e in es)
    # apply the edits: both files check clean with the new name
    from endocrine import check_file
    for f, doc_uri in (("main.endo", u), ("part.endo", pu)):
        p = server.root / f
        lines = p.read_text().split("\n")
        for e in sorted(changes[doc_uri], key=lambda e: (e["range"]["start"]["line"], -e["range"]["start"]["character"])):
            s, t = e["range"]["start"], e["range"]["end"]
            ln = lines[s["line"]]
            lines[s["line"]] = ln[:s["character"]] + e["newText"] + ln[t["character"]:]
        p.write_text("\n".join(lines))
    server.notify("workspace/didChangeWatchedFiles", {"changes": [{"uri": u, "type": 2}, {"uri": pu, "type": 2}]})
    res = check_file(server.root / "main.endo")
    assert res.ok and "strain" in [h.name for h in res.model.hormones]
    # a parameter and a state rename; an input is refused (the host names it)
    edit = server.result("textDocument/rename", {"textDocument": {"uri": pu}, "position": pos(PART, "gamma"),
                                                 "newName": "weight"})
    assert len(edit["changes"][pu]) == 2
    edit = server.result("textDocument/rename", {"textDocument": {"uri": u}, "position": pos(MAIN, "search"),
                                                 "newName": "explore"})
    assert len(edit["changes"][u]) == 1 and len(edit["changes"][pu]) == 4
    r = server.request("textDocument/rename", {"textDocument": {"uri": u}, "position": pos(MAIN, "at_nest"),
                                               "newName": "home"})
    assert "error" in r and "host profile" in r["error"]["message"]
    r = server.request("textDocument/rename", {"textDocument": {"uri": u}, "position": pos(MAIN, "calm"),
                                               "newName": "when"})
    assert "error" in r


def test_symbols_and_formatting(server):
    text = "model m host foraging\ninput avoiding:bool\nhormone h in 0..1 {decay 0.9  # keep me\nstimulus 0.1*avoiding}\n"
    u = open_doc(server, server.root / "f.endo", text)
    syms = server.result("textDocument/documentSymbol", {"textDocument": {"uri": u}})
    assert [(s["name"], s["detail"]) for s in syms] == [("avoiding", "input"), ("h", "hormone")]
    edits = server.result("textDocument/formatting", {"textDocument": {"uri": u},
                                                      "options": {"tabSize": 4, "insertSpaces": True}})
    (e,) = edits
    assert e["newText"] == ("model m host foraging\ninput avoiding: bool\nhormone h in 0..1 { decay 0.9  # keep me\n"
                            "    stimulus 0.1 * avoiding }\n")
    server.notify("textDocument/didChange", {"textDocument": {"uri": u, "version": 2},
                                             "contentChanges": [{"text": e["newText"]}]})
    assert server.result("textDocument/formatting", {"textDocument": {"uri": u},
                                                     "options": {"tabSize": 4, "insertSpaces": True}}) == []


def test_non_ascii_columns(server):
    # columns are UTF-16 units in the protocol: a doc string with an astral character before a name
    text = 'model m host foraging\ninput avoiding: bool\nlet x = 1 "\U0001F41D" let y = avoidng\n'
    u = open_doc(server, server.root / "u.endo", text)
    (d,) = [d for d in server.diagnostics(u) if d["code"] == "E104"]
    line = text.split("\n")[2]
    col = line.index("avoidng")
    assert d["range"]["start"] == {"line": 2, "character": col + 1}     # the bee is two UTF-16 units


def test_lsp_command_has_help():
    """`endocrine lsp --help` describes the server (and names the extra it needs)."""
    out = subprocess.run([sys.executable, "-m", "endocrine", "lsp", "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and "language server" in out.stdout and "endocrine[lsp]" in out.stdout


SHOT = """model sleepy host foraging
import "part.endo"
input at_nest: bool
input delivered: bool
param gamma_h = 5 "weight of a delivery on hunger"
hormone hunger in 0..250 "the drive to forage" {
    base 0.005
    decay 0.999
    stimulus gamma_h * delivered
}
override rest -> search when stress < hungr
output speed = 10 + * stress
"""


def render_editor(text: str, diags: list[dict], hover_at: dict, hover_md: str, path: Path):
    """Draw what an editor shows: the highlighted text (the Pygments lexer's colours), the
    server's diagnostics as wavy underlines with their messages, and a hover box."""
    import matplotlib
    from PIL import Image, ImageDraw, ImageFont
    from pygments.styles import get_style_by_name
    from endocrine.lang.lexer import EndoLexer
    fonts = Path(matplotlib.__file__).parent / "mpl-data" / "fonts" / "ttf"
    font = ImageFont.truetype(str(fonts / "DejaVuSansMono.ttf"), 15)
    small = ImageFont.truetype(str(fonts / "DejaVuSansMono.ttf"), 13)
    cw, lh, pad, gutter = font.getlength("m"), 22, 14, 44
    lines = text.rstrip("\n").split("\n")
    hover = [l for l in hover_md.split("\n") if l.strip() and not l.startswith("|---")]
    hover = [l.replace("**", "").replace("`", "").replace("|", " ").strip() for l in hover][:10]
    width = int(gutter + (max(len(l) for l in lines) + 3) * cw + 2 * pad + 330)
    height = int(pad * 2 + lh * (len(lines) + 1) + 18 * (len(hover) + 1) + 20 * len(diags) + 30)
    img = Image.new("RGB", (width, height), "#ffffff")
    d = ImageDraw.Draw(img)
    style = get_style_by_name("friendly")
    for i, _ in enumerate(lines):
        d.text((pad, pad + i * lh), f"{i + 1:>2}", font=small, fill="#999999")
    x0, y0 = pad + gutter, pad
    line, col = 0, 0
    for tok, val in EndoLexer().get_tokens(text):
        st = style.style_for_token(tok)
        for j, part in enumerate(val.split("\n")):
            if j:
                line, col = line + 1, 0
            if part:
                d.text((x0 + col * cw, y0 + line * lh), part, font=font, fill="#" + (st["color"] or "000000"))
                col += len(part)
    for dg in diags:
        s, e = dg["range"]["start"], dg["range"]["end"]
        y = y0 + s["line"] * lh + 19
        xa, xb = x0 + s["character"] * cw, x0 + max(e["character"], s["character"] + 1) * cw
        colour = "#e51400" if dg["severity"] == 1 else "#bf8803"
        pts = [(xa + k * 3, y + (2 if k % 2 else 0)) for k in range(int((xb - xa) / 3) + 1)]
        d.line(pts, fill=colour, width=1)
    # the hover box to the right of the text, joined to the hovered word
    bw = max(small.getlength(l) for l in hover) + 16
    hx = x0 + (max(len(l) for l in lines) + 3) * cw
    hy = y0 + hover_at["line"] * lh
    d.line([(x0 + (hover_at["character"] + 2) * cw, hy + 19), (hx, hy + 19)], fill="#c8c8c8")
    d.rectangle([hx, hy, hx + bw, hy + 18 * len(hover) + 10], fill="#f3f3f3", outline="#c8c8c8")
    for k, l in enumerate(hover):
        d.text((hx + 8, hy + 6 + 18 * k), l, font=small, fill="#1f1f1f")
    # the problems panel
    py = max(hy + 18 * len(hover) + 24, y0 + len(lines) * lh + 16)
    d.line([(0, py - 6), (width, py - 6)], fill="#dddddd")
    for k, dg in enumerate(diags):
        s = dg["range"]["start"]
        msg = dg["message"].split("\n")[0]
        d.text((pad, py + 20 * k), f"{dg['code']}  {s['line'] + 1}:{s['character'] + 1}  {msg}", font=small,
               fill="#e51400" if dg["severity"] == 1 else "#bf8803")
    img = img.crop((0, 0, width, int(py + 20 * len(diags) + 8)))
    path.parent.mkdir(parents=True, exist_ok=True)
    img.save(path)


def test_editor_screenshot(server, tmp_path):
    """docs/editor.md's picture, from the server's real answers (written to docs/images when
    ENDO_UPDATE_SCREENSHOTS=1)."""
    u = open_doc(server, server.root / "main.endo", SHOT)
    diags = server.diagnostics(u)
    assert sorted(d["code"] for d in diags) == ["E001", "E104"]
    at = pos(SHOT, "hunger in", offset=2)
    h = server.result("textDocument/hover", {"textDocument": {"uri": u}, "position": at})
    assert "| settling point | 5 |" in h["contents"]["value"]
    out = tmp_path / "editor.png"
    render_editor(SHOT, diags, at, h["contents"]["value"], out)
    from PIL import Image
    img = Image.open(out)
    assert img.size[0] > 400 and img.size[1] > 300
    assert len(img.convert("RGB").getcolors(1 << 24)) > 20         # colours: highlighting, squiggles
    if os.environ.get("ENDO_UPDATE_SCREENSHOTS"):
        target = Path(__file__).resolve().parents[1] / "docs" / "images" / "editor.png"
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(out.read_bytes())
    assert (Path(__file__).resolve().parents[1] / "docs" / "images" / "editor.png").is_file()


@pytest.mark.parametrize("text", [
    "", "# only a comment\n", "model", "model m host nowhere\nlet x = y\n", "model m host foraging\nhormone h in 0..1 {",
    "model m host foraging\nlet x = " + "(" * 100 + "1" + ")" * 100 + "\n", "model m host foraging\nimport \"nothere.endo\"\n",
    "model m host foraging\nimport \"r.endo\"\n", "\ufeffmodel m host foraging\r\nlet x = 1\r\n",
])
def test_bad_documents_get_answers_not_crashes(server, text):
    (server.root / "r.endo").write_text('model r host foraging\nimport "r.endo"\n')
    u = open_doc(server, server.root / "r.endo" if "r.endo" in text else server.root / "bad.endo", text)
    diags = server.diagnostics(u)
    assert all(d["code"][0] in "EW" for d in diags)
    assert diags or text.startswith("\ufeff")          # a byte-order mark and CRLFs are fine
    for line in range(2):
        for ch in (0, 8):
            p = {"textDocument": {"uri": u}, "position": {"line": line, "character": ch}}
            for method in ("textDocument/hover", "textDocument/definition", "textDocument/completion"):
                r = server.request(method, p)
                assert "error" not in r, (method, r)
            r = server.request("textDocument/references", {**p, "context": {"includeDeclaration": True}})
            assert "error" not in r
    assert "error" not in server.request("textDocument/documentSymbol", {"textDocument": {"uri": u}})
    assert server.result("textDocument/formatting", {"textDocument": {"uri": u},
                                                     "options": {"tabSize": 4, "insertSpaces": True}}) in ([], None)
