"""Editor support: the VS Code package, and its TextMate grammar checked against the Lark
grammar (every keyword) and the Pygments lexer (every bundled model, token by token)."""
import importlib.util
import json
import re
from pathlib import Path

import pytest
from pygments.token import Whitespace, Text

from endocrine.lang import lexer as L
from endocrine.lang.lexer import EndoLexer
from endocrine.lang.resolve import FUNCTIONS

ROOT = Path(__file__).resolve().parents[1]
VSCODE = ROOT / "editors" / "vscode"
MODELS = sorted((ROOT / "models").rglob("*.endo")) + sorted((ROOT / "tests" / "fixtures").rglob("*.endo"))


def _generator():
    spec = importlib.util.spec_from_file_location("endo_tm_generate", VSCODE / "generate.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


GEN = _generator()
GRAMMAR = json.loads((VSCODE / "syntaxes" / "endo.tmLanguage.json").read_text())


def test_grammar_is_generated_from_the_lexer():
    assert (VSCODE / "syntaxes" / "endo.tmLanguage.json").read_text() == GEN.text(), \
        "stale: run python editors/vscode/generate.py"


def test_keywords_match_the_lark_grammar():
    lark = (ROOT / "grammars" / "endo.lark").read_text()
    lark_words = set(re.findall(r'"([a-z_]+)"', lark))
    lexer_words = set(L.DECLARATIONS + L.NAMESPACE + L.CLAUSES + L.RESERVED + L.CONSTANTS)
    assert lark_words == lexer_words
    tm_words = set()
    for p in GRAMMAR["patterns"]:
        if "keyword" in p.get("name", "") or "constant.language" in p.get("name", "") or "captures" in p:
            tm_words |= set(re.findall(r"[a-z_]+", re.sub(r"\\[a-z]|\[.*?\]|\(\?[:=]", " ", p["match"])))
    assert lark_words <= tm_words
    builtins = next(p for p in GRAMMAR["patterns"] if p.get("name", "").startswith("support.function"))
    assert set(re.findall(r"[a-z_]+", builtins["match"].split(")")[0][5:])) == set(FUNCTIONS)


def tm_scopes(text: str) -> list:
    """Scopes per character, with TextMate's rule: per line, at the current position the pattern
    whose match starts first wins (the earlier pattern on a tie)."""
    pats = [(re.compile(p["match"]), p) for p in GRAMMAR["patterns"]]
    out = [None] * len(text)
    off = 0
    for line in text.split("\n"):
        pos = 0
        while pos < len(line):
            best = None
            for rx, p in pats:
                m = rx.search(line, pos)
                if m and m.end() > m.start() and (best is None or m.start() < best[0].start()):
                    best = (m, p)
            if best is None:
                break
            m, p = best
            if "name" in p:
                out[off + m.start():off + m.end()] = [p["name"]] * (m.end() - m.start())
            for g, c in p.get("captures", {}).items():
                s, e = m.span(int(g))
                out[off + s:off + e] = [c["name"]] * (e - s)
            pos = m.end()
        off += len(line) + 1
    return out


def pygments_scopes(text: str) -> list:
    out = [None] * len(text)
    for i, tok, val in EndoLexer().get_tokens_unprocessed(text):
        if tok in Whitespace or tok is Text:
            continue
        name = str(tok).removeprefix("Token.").removeprefix("Literal.")
        out[i:i + len(val)] = [GEN.SCOPES[name]] * len(val)
    return out


@pytest.mark.parametrize("path", MODELS, ids=lambda p: str(p.relative_to(ROOT)))
def test_textmate_grammar_colours_like_pygments(path):
    text = path.read_text()
    tm, py = tm_scopes(text), pygments_scopes(text)
    diffs = [(text.count("\n", 0, i) + 1, text[i], py[i], tm[i]) for i in range(len(text))
             if not text[i].isspace() and tm[i] != py[i]]
    assert not diffs, diffs[:5]


def test_every_scope_is_exercised():
    seen = set()
    for path in MODELS:
        seen |= set(tm_scopes(path.read_text()))
    assert set(GEN.SCOPES.values()) <= seen


def test_vscode_package():
    pkg = json.loads((VSCODE / "package.json").read_text())
    (lang,) = pkg["contributes"]["languages"]
    assert lang["id"] == "endo" and ".endo" in lang["extensions"]
    assert (VSCODE / lang["configuration"]).is_file()
    (gram,) = pkg["contributes"]["grammars"]
    assert gram["scopeName"] == GRAMMAR["scopeName"] and (VSCODE / gram["path"]).resolve() == \
        (VSCODE / "syntaxes" / "endo.tmLanguage.json").resolve()
    assert (VSCODE / pkg["main"]).is_file() and "onLanguage:endo" in pkg["activationEvents"]
    conf = json.loads((VSCODE / "language-configuration.json").read_text())
    assert conf["comments"]["lineComment"] == "#"
    js = (VSCODE / pkg["main"]).read_text()
    assert "vscode-languageclient" in js and "lsp" in js
    settings = pkg["contributes"]["configuration"]["properties"]
    assert settings["endocrine.server.command"]["default"] == ["endocrine", "lsp"]


def _node_textmate():
    import os
    import shutil
    import subprocess
    node = shutil.which("node")
    if node is None:
        return None, "node is not installed"
    env = dict(os.environ)
    extra = [str(VSCODE / "node_modules")] + ([env["ENDO_NODE_MODULES"]] if env.get("ENDO_NODE_MODULES") else [])
    env["NODE_PATH"] = os.pathsep.join(extra + ([env["NODE_PATH"]] if env.get("NODE_PATH") else []))
    ok = subprocess.run([node, "-e", "require('vscode-textmate'); require('vscode-oniguruma')"], env=env,
                        capture_output=True)
    if ok.returncode != 0:
        return None, ("vscode-textmate/vscode-oniguruma not installed "
                      "(npm install --prefix editors/vscode vscode-textmate vscode-oniguruma)")
    return (node, env), None


def test_real_textmate_engine_colours_like_pygments():
    """The same comparison with VS Code's own engine (Oniguruma regexes), when installed."""
    import subprocess
    found, why = _node_textmate()
    if found is None:
        pytest.skip(why)
    node, env = found
    files = [str(p) for p in MODELS]
    out = subprocess.run([node, str(VSCODE / "tokenize.js"), *files], env=env, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    for f in files:
        text = Path(f).read_text()
        py = pygments_scopes(text)
        off = 0
        for line, toks in zip(text.split("\n"), result[f]):
            for s, e, scope in toks:
                want = None if scope == "source.endo" else scope
                for i in range(s, min(e, len(line))):
                    if not line[i].isspace():
                        assert py[off + i] == want, (f, text.count("\n", 0, off) + 1, line[i], py[off + i], want)
            off += len(line) + 1
