"""``endocrine lsp``: a language server for .endo models (pygls, JSON-RPC over stdio).

What it offers an editor, all from the same front end as ``endocrine check``:

* diagnostics as you type: the check's catalog, spans and hints (every syntax error, the rest
  of the file still checked), over the file and everything it imports; a finding inside an
  imported module is shown on the ``import`` line that brings it in;
* hover: a hormone's static analysis (settling point, relevance window, reachable range,
  saturation), an input as the host profile describes it (type, unit, range, meaning), a
  parameter's value and doc, a state's behaviour, a builtin's signature;
* go to definition and find references, across imports and overrides (an ``override`` and
  what it overrides are one symbol); on an ``import`` line, the imported file;
* completion of names, states, message fields, the host profile's inputs and behaviours,
  types, keywords and builtins with their signatures; signature help inside a builtin's call;
* rename of a hormone, parameter, state, derived value or memory, in every file of the
  workspace that uses it (inputs, outputs and host families are named by the host: refused);
* document symbols, and formatting with :mod:`endocrine.lang.fmt`.

The editor-independent part (:class:`Workspace`) is plain Python; :func:`serve` wires it to
pygls. Positions are converted between the front end's 1-based code-point columns and the
protocol's 0-based UTF-16 ones.
"""
from __future__ import annotations

import os
import re
import stat
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from endocrine.lang import syntax as S
from endocrine.lang.diagnostics import Diagnostic, Span, too_deep
from endocrine.lang.explain import _f
from endocrine.lang.fmt import KEYWORDS, FormatError, format_text
from endocrine.lang.source import MAX_BYTES
from endocrine.lang.builtins import docs as builtin_docs
from endocrine.lang.loader import Loader, Merged
from endocrine.lang.resolve import BASIC_TYPES, FUNCTIONS, MESSAGE_META

# builtins: their signatures and docs come from the one table (endocrine/lang/builtins.py),
# through builtin_docs(): name -> (signature, doc), asked each time (a builtin may be registered later)
RENAMABLE = {"hormone", "param", "let", "memory", "state"}
DEBOUNCE_S = 0.3        # diagnostics wait for a pause this long in the edits
UINTEGER_MAX = 2 ** 31 - 1
KIND_WORD = {"let": "derived value", "param": "parameter"}


# ---- positions ---------------------------------------------------------------------------------
def _utf16(s: str) -> int:
    return len(s.encode("utf-16-le")) // 2


@lru_cache(maxsize=16)
def _lines(text: str) -> list[str]:
    # one split per text, not one per position (a file with thousands of diagnostics)
    return text.split("\n")


def to_lsp(text: str, line: int, col: int) -> tuple[int, int]:
    """1-based (line, code-point column) -> 0-based (line, UTF-16 character)."""
    lines = _lines(text)
    if not 1 <= line <= len(lines):
        return max(0, line - 1), 0
    return line - 1, _utf16(lines[line - 1][:max(0, col - 1)])


def from_lsp(text: str, line: int, character: int) -> tuple[int, int]:
    """0-based (line, UTF-16 character) -> 1-based (line, code-point column)."""
    lines = _lines(text)
    if not 0 <= line < len(lines):
        return line + 1, 1
    s, n = lines[line], 0
    for i, ch in enumerate(s):
        if n >= character:
            return line + 1, i + 1
        n += _utf16(ch)
    return line + 1, len(s) + 1


def real(path: str) -> str:
    return os.path.realpath(path)


# ---- occurrences: every definition and use of a name in a module ------------------------------
@dataclass(frozen=True)
class Occ:
    ns: str          # name | state | emit | output | func | import
    name: str
    span: Span
    is_def: bool


def occurrences(module: S.Module) -> list[Occ]:
    out: list[Occ] = []

    def ref(ns, name, span):
        out.append(Occ(ns, name, span, False))

    def define(ns, name, span):
        out.append(Occ(ns, name, span, True))

    def expr(e, shadow: frozenset):
        if e is None:
            return
        if isinstance(e, S.Name):
            if e.id not in shadow and e.id != "received":
                ref("name", e.id, e.span)
        elif isinstance(e, S.Unary):
            expr(e.operand, shadow)
        elif isinstance(e, S.Binary):
            expr(e.left, shadow)
            expr(e.right, shadow)
        elif isinstance(e, S.IfElse):
            expr(e.cond, shadow)
            expr(e.then, shadow)
            expr(e.other, shadow)
        elif isinstance(e, S.Index):
            expr(e.base, shadow)
            expr(e.index, shadow)
        elif isinstance(e, S.Attr):
            if isinstance(e.base, S.Name) and e.base.id in shadow:
                if e.name not in MESSAGE_META:
                    ref("emit", e.name, e.name_span)
            else:
                expr(e.base, shadow)
        elif isinstance(e, S.Call):
            if e.func in builtin_docs():
                ref("func", e.func, e.func_span)
            for a in e.args:
                if e.func == "in_state" and isinstance(a, S.Name):
                    ref("state", a.id, a.span)
                elif isinstance(a, S.Keyword):
                    expr(a.value, shadow)
                elif isinstance(a, (S.Comprehension, S.Selection)):
                    if a.source != "received":
                        ref("name", a.source, a.source_span)
                    inner = shadow | {a.var}
                    if isinstance(a, S.Comprehension):
                        expr(a.body, inner)
                    expr(a.where, inner)
                else:
                    expr(a, shadow)

    def rng(r, shadow=frozenset()):
        if r is not None:
            expr(r.lo, shadow)
            expr(r.hi, shadow)

    def index(fi):
        if fi is None:
            return frozenset()
        ref("name", fi.family, fi.family_span)
        return frozenset({fi.var})

    for it in module.items:
        if isinstance(it, S.Import):
            ref("import", it.path, it.span)
        elif isinstance(it, S.FamilyDecl):
            define("name", it.name, it.name_span)
        elif isinstance(it, S.ParamDecl):
            define("name", it.name, it.name_span)
            expr(it.default, frozenset())
            rng(it.range)
        elif isinstance(it, S.InputDecl):
            define("name", it.name, it.name_span)
            if it.type not in BASIC_TYPES:
                ref("name", it.type, it.type_span)
        elif isinstance(it, S.HormoneDecl):
            define("name", it.name, it.name_span)
            sh = index(it.index)
            rng(it.range, sh)
            for cl in it.clauses:
                expr(cl.expr, sh)
                if cl.cond:
                    expr(cl.cond[1], sh)
        elif isinstance(it, S.LetDecl):
            define("name", it.name, it.name_span)
            expr(it.expr, index(it.index))
        elif isinstance(it, S.MemoryDecl):
            define("name", it.name, it.name_span)
            if it.type not in BASIC_TYPES:
                ref("name", it.type, it.type_span)
            expr(it.init, frozenset())
            for cl in it.clauses:
                if cl.kind == "enter" and cl.state:
                    ref("state", cl.state, cl.state_span)
                expr(cl.cond, frozenset())
                expr(cl.expr, frozenset())
        elif isinstance(it, S.EmitDecl):
            define("emit", it.name, it.name_span)
            sh = index(it.index)
            if it.expr is None:
                ref("name", it.name, it.name_span)
            else:
                expr(it.expr, sh)
        elif isinstance(it, S.OutputDecl):
            define("output", it.name, it.name_span)
            expr(it.expr, frozenset())
        elif isinstance(it, S.StatesBlock):
            for st in it.states:
                define("state", st.name, st.name_span)
        elif isinstance(it, S.InitialDecl):
            ref("state", it.state, it.name_span)
        elif isinstance(it, S.Transition):
            ref("state", it.src, it.src_span)
            ref("state", it.dst, it.dst_span)
            expr(it.guard, frozenset())
        elif isinstance(it, S.EntryBlock):
            ref("state", it.state, it.state_span)
            for a in it.assignments:
                ref("name", a.name, a.name_span)
                expr(a.expr, frozenset())
    return out


def _tables(m: Merged) -> dict[str, dict]:
    return {"name": m.names, "state": m.states, "emit": m.emits, "output": m.outputs}


def _contains(span: Span, line: int, col: int) -> bool:
    return span.line == line == span.end_line and span.col <= col <= span.end_col


# ---- the index of a set of files -------------------------------------------------------------
class Index:
    """Occurrences of every loaded file, each resolved to the definition it names in that file's
    namespace; definitions linked through imports (overrides, identical restatements) are one
    symbol (a union-find over definition spans)."""

    def __init__(self, loader: Loader):
        self.loader = loader
        self.parent: dict[tuple, tuple] = {}
        self.occs: dict[str, list[tuple[Occ, tuple | None]]] = {}    # real path -> (occ, target)
        self.defs: dict[tuple, object] = {}                          # target key -> loader.Def
        merged = [m for m in loader.cache.values() if m is not None]
        self.by_file: dict[str, Merged] = {real(m.module.file): m for m in merged}
        for m in merged:
            tables = _tables(m)
            for ns, tab in tables.items():
                for d in tab.values():
                    self.defs[self.key(d.span)] = d
            lst = []
            for o in occurrences(m.module):
                target = None
                if o.ns in tables:
                    d = tables[o.ns].get(o.name)
                    if o.is_def:
                        target = self.key(o.span)
                        if d is not None:
                            self.union(target, self.key(d.span))
                    elif d is not None:
                        target = self.key(d.span)
                lst.append((o, target))
            self.occs[real(m.module.file)] = lst
            for child in self.children(m):
                ctabs = _tables(child)
                for ns, tab in tables.items():
                    for name, d in tab.items():
                        cd = ctabs[ns].get(name)
                        if cd is not None:
                            self.union(self.key(d.span), self.key(cd.span))

    @staticmethod
    def key(span: Span) -> tuple:
        return (real(span.file), span.line, span.col, span.end_line, span.end_col)

    def find(self, k):
        while self.parent.get(k, k) != k:
            k = self.parent[k]
        return k

    def union(self, a, b):
        ra, rb = self.find(a), self.find(b)
        if ra != rb:
            self.parent[ra] = rb

    def children(self, m: Merged) -> list[Merged]:
        base = Path(real(m.module.file)).parent
        out = []
        for it in m.module.items:
            if isinstance(it, S.Import):
                c = self.loader.cache.get(real(str(base / it.path)))
                if c is not None:
                    out.append(c)
        return out

    def at(self, path: str, line: int, col: int) -> tuple[Occ, tuple | None] | None:
        best = None
        for o, t in self.occs.get(real(path), []):
            if _contains(o.span, line, col):
                if best is None or o.span.col > best[0].span.col:   # the innermost (rightmost start)
                    best = (o, t)
        return best

    def symbol(self, o: Occ, target) -> list[tuple[Occ, tuple | None]]:
        """Every occurrence (definitions and uses, in every file) of the symbol."""
        if target is None:
            return [(o, target)]
        root = self.find(target)
        return [(x, t) for lst in self.occs.values() for x, t in lst
                if x.ns == o.ns and t is not None and self.find(t) == root]


# ---- one document's analysis ---------------------------------------------------------------------
@dataclass
class Analysed:
    path: str
    text: str
    result: object           # frontend.CheckResult
    loader: Loader
    merged: Merged | None


def analyse_document(path: str, text: str, overlay: dict[str, str]) -> Analysed:
    from endocrine.lang.frontend import CheckResult, _finish
    loader = Loader(overlay={**overlay, path: text})
    try:
        merged = loader.load_path(Path(path), path)
        res = _finish(path, loader, merged)
    except RecursionError:
        merged = None
        res = CheckResult(path, None, [too_deep(Span(file=path, line=1, col=1, end_line=1, end_col=2))],
                          loader.sources)
    return Analysed(path, text, res, loader, merged)


# ---- what can stand at the cursor ------------------------------------------------------------
_ITEM_KEYWORDS = {"import", "family", "param", "input", "hormone", "let", "memory", "emit", "output", "states",
                  "initial", "override", "on", "tick"}
_OPERAND_WORDS = {"if", "not", "true", "false"}
_AFTER_OPERAND = {"and", "or", "then", "else", "in", "unless"}
_CLAUSE_KEYWORDS = {"base", "decay", "init", "stimulus", "inhibitor", "when", "unless", "over"}
_EXPR_BEFORE = {"=", "when", "unless", "stimulus", "inhibitor", "base", "decay", "init", "over", "(", ",", "[",
                "and", "or", "not", "if", "then", "else", "+", "-", "*", "/", "<", ">", "!", "..", ":", "where",
                "every", "on", "in", "**"}


def completion_context(text: str, offset: int) -> str:
    r"""What can stand at ``offset``, for completion: ``none`` (in a comment or a string, or
    where a new name is being defined), ``header``, ``host``, ``item`` (a new definition or a
    transition), ``field`` (after ``m.``), ``type``, ``input`` (after ``input``), ``behaviour``,
    ``state``, ``when``, ``operand`` / ``operand-in-call`` (a value inside an expression),
    ``operator`` (after a value: what continues the expression) or ``clause`` (in a hormone's
    body).

    >>> completion_context("model m host foraging\ninput ", 28)
    'input'
    >>> completion_context("model m host foraging\na -> b when x and ", 40)
    'operand'
    """
    from endocrine.lang.parse import _LEX, item_starts, tokens
    head = text[:offset]
    line_head = head[head.rfind("\n") + 1:]
    last = None
    for last in _LEX.finditer(line_head):
        pass
    if last is not None and last.end() == len(line_head):
        if last.lastgroup == "comment":
            return "none"
        if last.lastgroup == "string" and not re.fullmatch(r'"([^"\\\n]|\\.)*"', last.group()):
            return "none"
    if re.search(r"\b[A-Za-z_]\w*\.\w*$", line_head):
        return "field"
    toks = tokens(head)
    if toks and toks[-1][0] == "name" and toks[-1][1] + len(toks[-1][2]) == offset:
        toks = toks[:-1]                # the word being typed: the editor filters by it
    if not toks:
        return "header"
    tail = [w for _, _, w in toks[-2:]]
    if tail in (["on", "enter"], ["in_state", "("]):
        return "state"
    starts = item_starts(head, toks)
    if toks[0][2] != "model":
        return "none"
    if len(starts) <= 1:                # still in the model header: model NAME ["doc"] host NAME
        words = [w for _, _, w in toks]
        if "host" in words:
            return "none" if words[-1] == "host" else "item"
        return "host" if len(words) >= 2 else "none"
    item = [t for t in toks if t[1] >= starts[-1]]
    if item and item[0][2] == "override":
        item = item[1:]
    words = [w for _, _, w in item]
    new_line = line_head.strip() == "" or (toks[-1][1] < offset - len(line_head))
    if not words:
        return "item"
    first, last_w = words[0], words[-1]
    opened = words.count("{") - words.count("}")
    if "{" in words and opened <= 0:
        return "item"                   # a block that is closed: what follows is a new item
    if first in ("param", "input", "hormone", "let", "memory", "emit", "output", "family") and len(words) == 1:
        return "input" if first == "input" else "none"
    if first in ("input", "memory") and len(words) == 3 and last_w == ":":
        return "type"
    if first == "input":
        return "item" if new_line else "none"
    if first == "states":
        return "behaviour" if last_w == ":" and opened > 0 else "none"
    if first == "initial":
        return "state" if len(words) == 1 else "item"
    if first in ("import", "tick"):
        return "item" if len(words) >= 2 and new_line else "none"
    if first == "on" and len(words) >= 2 and words[1] == "enter":
        if len(words) == 2:
            return "state"
        if opened <= 0:
            return "none"
        if last_w in ("{",) or (new_line and last_w not in _EXPR_BEFORE):
            return "operand"            # an assignment: 'NAME = ...'
    elif len(item) >= 2 and item[0][0] == "name" and item[1][0] == "arrow":
        if len(words) == 2:
            return "state"
        if len(words) == 3:
            return "when"
    elif first == "hormone" and opened > 0 and (last_w == "{" or new_line and last_w not in _EXPR_BEFORE):
        return "clause"
    elif first == "memory" and opened > 0 and (last_w == "{" or new_line and last_w not in _EXPR_BEFORE):
        return "clause"
    if last_w in _EXPR_BEFORE or last_w in ("<=", ">=", "==", "!="):
        depth = sum(1 if w == "(" else -1 if w == ")" else 0 for w in words)
        return "operand-in-call" if depth > 0 else "operand"
    if new_line and opened <= 0:
        return "item"
    return "operator"


class Workspace:
    """The open documents and the folders they live in; every feature, without the protocol."""

    def __init__(self, roots: list[str] | None = None):
        self.roots = [real(r) for r in roots or []]
        self.docs: dict[str, str] = {}          # real path -> text
        self._cache: dict[str, Analysed] = {}
        self._index: Index | None = None

    # -- documents --
    def open(self, path: str, text: str):
        self.docs[real(path)] = text
        self.invalidate()

    def close(self, path: str):
        self.docs.pop(real(path), None)
        self.invalidate()

    def invalidate(self):
        """Forget what was worked out (a document or a file on disk changed)."""
        self._cache.clear()
        self._index = None

    def analysed(self, path: str) -> Analysed:
        p = real(path)
        if p not in self._cache:
            text = self.docs.get(p)
            if text is None:
                text = self.text_of(p)          # "" for a file that cannot be read
            self._cache[p] = analyse_document(p, text, self.docs)
        return self._cache[p]

    def text_of(self, path: str) -> str:
        p = real(path)
        if p in self.docs:
            return self.docs[p]
        try:        # never a named pipe (reading it would wait forever), a device or a huge file
            st = os.stat(p)
            if not stat.S_ISREG(st.st_mode) or st.st_size > MAX_BYTES:
                return ""
            return Path(p).read_text(encoding="utf-8", errors="replace")
        except (OSError, ValueError):
            return ""

    def index(self) -> Index:
        """Every open document and every model file under the workspace folders."""
        if self._index is None:
            self._index = self._build_index()
        return self._index

    def _build_index(self) -> Index:
        loader = Loader(overlay=dict(self.docs))
        files = list(self.docs)
        for r in self.roots:
            files += [str(p) for p in _model_files(Path(r))]
        for f in dict.fromkeys(files):
            try:
                loader.load_path(Path(f), f)
            except RecursionError:
                pass
        return Index(loader)

    # -- diagnostics --
    def diagnostics(self, path: str) -> list[Diagnostic]:
        """The document's own findings, and those of its imports placed on the import lines."""
        a = self.analysed(path)
        p = real(path)
        own, imported = [], []
        for d in a.result.diagnostics:
            if d.span is None or real(d.span.file) == p:
                own.append(d)
            else:
                imported.append(d)
        if imported and a.merged is not None:
            idx_loader = a.loader
            for it in a.merged.module.items:
                if not isinstance(it, S.Import):
                    continue
                child = idx_loader.cache.get(real(str(Path(p).parent / it.path)))
                files = {real(f) for f in child.files} if child is not None else {real(str(Path(p).parent / it.path))}
                mine = [d for d in imported if real(d.span.file) in files]
                imported = [d for d in imported if d not in mine]
                for d in mine:
                    own.append(Diagnostic(d.code, f"in {d.span}: {d.message}", it.span, d.notes, d.hint))
        for d in imported:   # an import that failed to load leaves findings with no line to go on
            own.append(Diagnostic(d.code, f"in {d.span}: {d.message}", None, d.notes, d.hint))
        return own

    # -- hover --
    def hover(self, path: str, line: int, col: int) -> tuple[str, Span] | None:
        idx = self.index()
        hit = idx.at(path, line, col)
        if hit is None:
            return None
        o, target = hit
        if o.ns == "func":
            sig, doc = builtin_docs()[o.name]
            return f"```endo\n{sig}\n```\n{doc}", o.span
        if o.ns == "import":
            return f"module `{o.name}`", o.span
        d = idx.defs.get(target) if target is not None else None
        if d is None:
            return None
        a = self.analysed(path)
        return _describe(d, a, self.text_of(d.file)), o.span

    # -- definition, references --
    def definition(self, path: str, line: int, col: int) -> list[Span]:
        idx = self.index()
        hit = idx.at(path, line, col)
        if hit is None:
            return []
        o, target = hit
        if o.ns == "import":
            f = Path(real(path)).parent / o.name
            return [Span(file=str(f), line=1, col=1, end_line=1, end_col=1)] if f.is_file() else []
        if target is None:
            return []
        first = idx.defs.get(target)
        spans = [first.span] if first is not None else []
        for x, _ in idx.symbol(o, target):
            if x.is_def and x.span not in spans:
                spans.append(x.span)
        return spans

    def hidden(self, name: str) -> list[tuple[str, int]]:
        """(file, line) of every mention of ``name`` inside a definition that does not parse, in
        the files the index holds: occurrences that references and rename cannot see."""
        from endocrine.lang.parse import tokens
        loader = self.index().loader
        out = []
        for display, parsed in loader.broken.items():
            text = loader.sources.get(display, "")
            for lo, hi in parsed.broken:
                for kind, off, word in tokens(text[lo:hi]):
                    if kind == "name" and word == name:
                        out.append((display, text.count("\n", 0, lo + off) + 1))
        return sorted(set(out))

    def _refuse_if_hidden(self, name: str, what: str):
        hidden = self.hidden(name)
        if hidden:
            where = ", ".join(f"{Path(f).name}:{ln}" for f, ln in hidden[:5]) + (" ..." if len(hidden) > 5 else "")
            raise ValueError(f"cannot {what} '{name}' while a syntax error hides some of its occurrences "
                             f"({where}); fix the syntax error first")

    def references(self, path: str, line: int, col: int, include_declaration: bool = True) -> list[Span]:
        """Every occurrence; ValueError when a definition that does not parse mentions the name."""
        idx = self.index()
        hit = idx.at(path, line, col)
        if hit is None or hit[0].ns in ("func", "import"):
            return []
        self._refuse_if_hidden(hit[0].name, "list the references of")
        return sorted({x.span for x, _ in idx.symbol(*hit) if include_declaration or not x.is_def},
                      key=lambda s: (s.file, s.line, s.col))

    # -- rename --
    def rename(self, path: str, line: int, col: int, new: str) -> dict[str, list[tuple[Span, str]]]:
        """Edits by real path; ValueError with a reason when the rename is refused."""
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", new) or new in KEYWORDS or new in FUNCTIONS \
                or new == "received":
            raise ValueError(f"'{new}' is not a name that can be defined")
        idx = self.index()
        hit = idx.at(path, line, col)
        if hit is None or hit[1] is None:
            raise ValueError("there is no defined name here to rename")
        o, target = hit
        d = idx.defs.get(target)
        kind = d.kind if d is not None else o.ns
        if kind not in RENAMABLE:
            raise ValueError(f"a {KIND_WORD.get(kind, kind)} is named by the host profile and cannot be renamed"
                             if kind in ("input", "output", "family") else f"cannot rename a name of kind '{kind}' here")
        self._refuse_if_hidden(o.name, "rename")
        occs = idx.symbol(o, target)
        # 'emit NAME' (no expression) sends the value as field NAME: its readers (m.NAME) follow
        for x, _ in list(occs):
            if x.ns == "name" and not x.is_def:
                for y, t in idx.occs.get(real(x.span.file), []):
                    if y.ns == "emit" and y.is_def and y.span == x.span and t is not None:
                        occs += idx.symbol(y, t)
        names = idx.by_file
        for x, _ in occs:
            m = names.get(real(x.span.file))
            clash = m is not None and new in (m.states if o.ns == "state" else m.names)
            if clash:
                raise ValueError(f"'{new}' is already defined in {x.span.file}")
        edits: dict[str, list[tuple[Span, str]]] = {}
        for x, _ in occs:
            edits.setdefault(real(x.span.file), [])
            if x.span not in [s for s, _ in edits[real(x.span.file)]]:
                edits[real(x.span.file)].append((x.span, new))
        return edits

    # -- symbols --
    def symbols(self, path: str) -> list[tuple[str, str, Span, Span, list]]:
        """(name, kind, span, name span, children) for the document's own definitions."""
        a = self.analysed(path)
        mod = a.loader.modules.get(real(path)) or a.loader.modules.get(path)
        if mod is None:
            return []
        out = []
        for it in mod.items:
            if isinstance(it, S.StatesBlock):
                kids = [(st.name, "state", st.span, st.name_span, []) for st in it.states]
                out.append(("states", "states", it.span, it.span, kids))
            elif isinstance(it, S.Transition):
                out.append((f"{it.src} -> {it.dst}", "transition", it.span, it.src_span, []))
            elif isinstance(it, S.InitialDecl):
                out.append((f"initial {it.state}", "initial", it.span, it.name_span, []))
            elif isinstance(it, S.EntryBlock):
                out.append((f"on enter {it.state}", "entry", it.span, it.state_span, []))
            elif isinstance(it, S.Import):
                out.append((f"import {it.path}", "import", it.span, it.span, []))
            else:
                kind = {S.FamilyDecl: "family", S.ParamDecl: "param", S.InputDecl: "input",
                        S.HormoneDecl: "hormone", S.LetDecl: "let", S.MemoryDecl: "memory",
                        S.EmitDecl: "emit", S.OutputDecl: "output"}[type(it)]
                out.append((it.name, kind, it.span, it.name_span, []))
        return out

    # -- completion --
    def completions(self, path: str, line: int, col: int) -> list[dict]:
        """Items as dicts: label, kind, detail, documentation, insert; by what can stand at the
        cursor (see :func:`completion_context`)."""
        text = self.text_of(path)
        lines = text.split("\n")
        before = lines[line - 1][:col - 1] if 1 <= line <= len(lines) else ""
        offset = sum(len(l) + 1 for l in lines[:max(0, line - 1)]) + len(before)
        ctx = completion_context(text, offset)
        if ctx == "none":
            return []
        a = self.analysed(path)
        m, prof = a.merged, a.result.profile
        host = m.host if m is not None else None
        if host is None:
            hm = re.match(r"\s*(?:#[^\n]*\n\s*)*model\s+\w+(?:\s+\"(?:[^\"\\\n]|\\.)*\")?\s+host\s+(\w+)", text)
            host = hm.group(1) if hm else None
        if prof is None and host:
            try:
                from endocrine.lang.profiles import load_profile
                prof = load_profile(host)
            except Exception:
                prof = None
        items: list[dict] = []

        def add(label, kind, detail="", doc="", insert=None):
            items.append({"label": label, "kind": kind, "detail": detail, "documentation": doc,
                          "insert": insert or label})

        def keywords(words):
            for k in sorted(words):
                add(k, "keyword", "keyword")

        def states():
            for n, d in (m.states.items() if m else ()):
                add(n, "state", f"state: {d.decl.behaviour}", d.decl.doc or "")

        if ctx == "field":
            for name in sorted(m.emits if m else ()):
                add(name, "field", "message field (emitted by the sender)")
            add("distance", "field", "message: distance to the sender (cm)")
            add("bearing", "field", "message: bearing of the sender (radians, positive = left)")
            return items
        if ctx == "type":
            for t in ("bool", "int", "float"):
                add(t, "type", "type")
            for n, d in (m.names.items() if m else ()):
                if d.kind == "family":
                    add(n, "type", "a member of family " + n)
            return items
        if ctx == "input":
            for n, spec in (prof.inputs.items() if prof is not None else ()):
                if m is None or n not in m.names:
                    add(n, "input", f"host input: {spec.type}{' (' + spec.unit + ')' if spec.unit else ''}",
                        spec.doc, f"{n}: {spec.type}")
            return items
        if ctx == "behaviour":
            for n, doc in (prof.behaviours.items() if prof is not None else ()):
                add(n, "behaviour", f"behaviour of host {prof.name}", doc)
            return items
        if ctx == "state":
            states()
            return items
        if ctx == "when":
            keywords({"when"})
            return items
        if ctx == "header":
            keywords({"model"})
            return items
        if ctx == "host":
            keywords({"host"})
            return items
        if ctx == "item":
            keywords(_ITEM_KEYWORDS)
            states()                        # a transition starts with a state: 'search -> rest when ...'
            return items
        if ctx == "clause":
            keywords(_CLAUSE_KEYWORDS | {"every"})
            return items
        if ctx == "operator":
            keywords(_AFTER_OPERAND | _CLAUSE_KEYWORDS | {"for", "where"})
            return items
        # an expression: the values a model can read, the builtins, the words of an expression
        if m is not None:
            for n, d in m.names.items():
                if d.kind == "family" and ctx == "operand":
                    add(n, d.kind, f"family ({Path(d.file).name})", d.decl.doc or "")
                elif d.kind in ("param", "input", "hormone", "let", "memory"):
                    add(n, d.kind, f"{KIND_WORD.get(d.kind, d.kind)} ({Path(d.file).name})", d.decl.doc or "")
        if prof is not None:
            for n, spec in prof.inputs.items():
                if m is None or n not in m.names:
                    add(n, "input", f"host input: {spec.type} (declare it: input {n}: {spec.type})", spec.doc)
        for f, (sig, doc) in builtin_docs().items():
            add(f, "function", sig, doc, f)
        keywords(_OPERAND_WORDS | ({"received"} if ctx == "operand-in-call" else set()))
        return items

    # -- signature help --
    def signature(self, path: str, line: int, col: int) -> tuple[str, str, int] | None:
        """(signature, doc, argument index) of the builtin call the cursor is inside."""
        lines = self.text_of(path).split("\n")
        if not 1 <= line <= len(lines):
            return None
        before = lines[line - 1][:col - 1]
        depth, commas = 0, 0
        for i in range(len(before) - 1, -1, -1):
            ch = before[i]
            if ch in ")]":
                depth += 1
            elif ch in "([":
                if depth == 0:
                    if ch == "[":
                        return None
                    m = re.search(r"([A-Za-z_]\w*)\s*$", before[:i])
                    docs = builtin_docs()
                    if m and m.group(1) in docs:
                        sig, doc = docs[m.group(1)]
                        return sig, doc, commas
                    return None
                depth -= 1
            elif ch == "," and depth == 0:
                commas += 1
        return None

    # -- formatting --
    def format(self, path: str) -> str | None:
        text = self.text_of(path)
        try:
            out = format_text(text, path)
        except FormatError:
            return None
        return out


def _model_files(root: Path, limit: int = 2000) -> list[Path]:
    out = []
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames[:] = [d for d in dirnames if not d.startswith(".") and d not in
                       ("node_modules", "__pycache__", "venv", "site-packages")]
        out += [Path(dirpath) / f for f in filenames if f.endswith(".endo")]
        if len(out) >= limit:
            break
    return sorted(out[:limit])


def _source_text(text: str, span: Span | None) -> str:
    if span is None:
        return ""
    lines = text.split("\n")
    if span.line == span.end_line:
        return lines[span.line - 1][span.col - 1:span.end_col - 1] if span.line <= len(lines) else ""
    part = [lines[span.line - 1][span.col - 1:]] + lines[span.line:span.end_line - 1] + \
        [lines[span.end_line - 1][:span.end_col - 1]]
    return "\n".join(part)


def _describe(d, a: Analysed, text: str) -> str:
    """Markdown for a definition: what it is, and what the analysis and the host say about it."""
    res = a.result
    decl, kind, name = d.decl, d.kind, d.name
    head = f"**{KIND_WORD.get(kind, kind)}** `{name}`"
    where = f"defined in `{Path(d.file).name}` line {d.span.line}"
    lines = [head]
    doc = getattr(decl, "doc", None)
    if doc:
        lines.append(doc)
    if kind == "hormone":
        row = res.analysis.hormones.get(name) if res.analysis is not None else None
        written = f"{_source_text(text, decl.range.lo.span)}..{_source_text(text, decl.range.hi.span)}"
        values = f"{_f(row.lo)}..{_f(row.hi)}" if row is not None and row.lo is not None and row.hi is not None else None
        lines.append(f"range {written}" + (f" (= {values})" if values and values != written else "")
                     + (f", one per member of `{decl.index.family}`" if decl.index else ""))
        if row is not None:
            lines += ["", "| | |", "|---|---|",
                      f"| settling point | {_f(row.settling)} |",
                      f"| relevance window | {_f(row.window, 5)} ticks |",
                      f"| reachable range | {_f(row.reach_lo)}..{_f(row.reach_hi)} |",
                      f"| saturates | {'yes' if row.saturates else 'no'} |",
                      f"| decay, base | {_f(row.decay, 6)}, {_f(row.base)} |",
                      f"| max stimulus per tick | {_f(row.stimulus_hi)} |"]
        else:
            lines.append("(no analysis: the model has errors that stop it)")
    elif kind == "input":
        lines.append(f"declared `{decl.type}`" + (f" in {_source_text(text, decl.range.span)[3:].strip()}"
                                                  if decl.range else ""))
        prof = res.profile
        spec = prof.inputs.get(name) if prof is not None else None
        if spec is not None:
            rng = f", range {_f(spec.range[0])}..{_f(spec.range[1])}" if spec.range else ""
            unit = f", unit {spec.unit}" if spec.unit else ""
            lines.append(f"host `{prof.name}`: type `{spec.type}`{unit}{rng}")
            if spec.doc:
                lines.append(f"meaning: {spec.doc}")
        elif prof is not None:
            lines.append(f"host `{prof.name}` does not provide it")
    elif kind == "param":
        value = res.analysis.params.get(name) if res.analysis is not None else None
        lines.append(f"= `{_source_text(text, decl.default.span)}`"
                     + (f" (value {_f(value, 6)})" if value is not None else ""))
        if decl.range:
            lines.append(f"range {_source_text(text, decl.range.span)[3:].strip()}")
    elif kind == "state":
        prof = res.profile
        beh = prof.behaviours.get(decl.behaviour) if prof is not None else None
        lines.append(f"behaviour `{decl.behaviour}`" + (f": {beh}" if beh else ""))
    elif kind in ("let", "output", "emit"):
        e = getattr(decl, "expr", None)
        if e is not None:
            lines.append(f"= `{_source_text(text, e.span)}`")
    elif kind == "memory":
        lines.append(f"type `{decl.type}`, starts at `{_source_text(text, decl.init.span)}`")
    elif kind == "family":
        if decl.members is not None:
            lines.append("members: " + ", ".join(decl.members))
        else:
            prof = res.profile
            spec = prof.families.get(name) if prof is not None else None
            lines.append("members from the host" + (f": {spec.doc}" if spec is not None and spec.doc else ""))
    lines.append("")
    lines.append(f"_{where}_")
    return "\n".join(lines)


# ---- the protocol ----------------------------------------------------------------------------------
def make_server():
    from lsprotocol import types as T
    from pygls.lsp.server import LanguageServer
    from pygls.uris import from_fs_path, to_fs_path

    from endocrine._version import __version__

    server = LanguageServer("endocrine", __version__)
    ws = Workspace()

    def path_of(uri: str) -> str:
        path = to_fs_path(uri) if isinstance(uri, str) and uri.startswith("file:") else None
        if not path or "\x00" in path:
            from pygls.exceptions import JsonRpcInvalidParams
            raise JsonRpcInvalidParams(f"not a file URI: {str(uri)[:200]!r}")
        return path

    def rng(span: Span | None) -> T.Range:
        if span is None:
            return T.Range(T.Position(0, 0), T.Position(0, 1))
        text = ws.text_of(span.file)
        l1, c1 = to_lsp(text, span.line, span.col)
        l2, c2 = to_lsp(text, span.end_line, span.end_col)
        return T.Range(T.Position(l1, c1), T.Position(l2, c2))

    def loc(span: Span) -> T.Location:
        return T.Location(uri=from_fs_path(real(span.file)), range=rng(span))

    def pos(uri: str, p: T.Position) -> tuple[str, int, int]:
        if not (0 <= p.line <= UINTEGER_MAX and 0 <= p.character <= UINTEGER_MAX):
            from pygls.exceptions import JsonRpcInvalidParams
            raise JsonRpcInvalidParams(f"position {p.line}:{p.character} is out of range (0..{UINTEGER_MAX})")
        path = path_of(uri)
        line, col = from_lsp(ws.text_of(path), p.line, p.character)
        return path, line, col

    def publish(uri: str):
        path = path_of(uri)
        out = []
        for d in ws.diagnostics(path):
            msg = d.message
            if d.hint:
                msg += f"\nhint: {d.hint}"
            for n in d.notes:
                msg += f"\nnote: {n}"
            out.append(T.Diagnostic(range=rng(d.span), message=msg, code=d.code, source="endocrine",
                                    severity=T.DiagnosticSeverity.Warning if d.severity == "warning"
                                    else T.DiagnosticSeverity.Error))
        server.text_document_publish_diagnostics(T.PublishDiagnosticsParams(uri=uri, diagnostics=out))

    def publish_all():
        import time
        t0 = time.perf_counter()
        for p in list(ws.docs):
            publish(from_fs_path(p))
        server.analyses += 1
        server.window_log_message(T.LogMessageParams(
            type=T.MessageType.Log, message=f"endocrine: analysed {len(ws.docs)} open file(s) in "
                                            f"{(time.perf_counter() - t0) * 1000:.0f} ms"))

    server.analyses = 0
    server.pending = None

    def publish_later():
        """Analyse once a burst of edits has stopped for DEBOUNCE_S (one analysis per burst)."""
        import asyncio
        if server.pending is not None:
            server.pending.cancel()
        loop = asyncio.get_running_loop()
        server.pending = loop.call_later(DEBOUNCE_S, run_pending)

    def run_pending():
        server.pending = None
        publish_all()

    @server.feature(T.INITIALIZED)
    def initialized(ls, params):
        folders = ls.workspace.folders if hasattr(ls.workspace, "folders") else {}
        roots = [to_fs_path(f.uri) for f in folders.values() if f.uri.startswith("file:")] if folders else []
        roots = [r for r in roots if r and "\x00" not in r]
        if not roots and ls.workspace.root_path:
            roots = [ls.workspace.root_path]
        ws.roots = [real(r) for r in roots]
        ws.invalidate()

    @server.feature(T.TEXT_DOCUMENT_DID_OPEN)
    def did_open(ls, params: T.DidOpenTextDocumentParams):
        ws.open(path_of(params.text_document.uri), params.text_document.text)
        publish_all()

    @server.feature(T.TEXT_DOCUMENT_DID_CHANGE)
    def did_change(ls, params: T.DidChangeTextDocumentParams):
        doc = ls.workspace.get_text_document(params.text_document.uri)
        ws.open(path_of(params.text_document.uri), doc.source)
        publish_later()

    @server.feature(T.TEXT_DOCUMENT_DID_SAVE)
    def did_save(ls, params: T.DidSaveTextDocumentParams):
        ws.invalidate()
        publish_all()

    @server.feature(T.WORKSPACE_DID_CHANGE_WATCHED_FILES)
    def did_change_watched(ls, params: T.DidChangeWatchedFilesParams):
        ws.invalidate()
        publish_all()

    @server.feature(T.TEXT_DOCUMENT_DID_CLOSE)
    def did_close(ls, params: T.DidCloseTextDocumentParams):
        ws.close(path_of(params.text_document.uri))
        server.text_document_publish_diagnostics(
            T.PublishDiagnosticsParams(uri=params.text_document.uri, diagnostics=[]))
        publish_all()

    @server.feature(T.TEXT_DOCUMENT_HOVER)
    def hover(ls, params: T.HoverParams):
        h = ws.hover(*pos(params.text_document.uri, params.position))
        if h is None:
            return None
        md, span = h
        return T.Hover(contents=T.MarkupContent(kind=T.MarkupKind.Markdown, value=md), range=rng(span))

    @server.feature(T.TEXT_DOCUMENT_DEFINITION)
    def definition(ls, params: T.DefinitionParams):
        return [loc(s) for s in ws.definition(*pos(params.text_document.uri, params.position))]

    @server.feature(T.TEXT_DOCUMENT_REFERENCES)
    def references(ls, params: T.ReferenceParams):
        inc = params.context.include_declaration if params.context else True
        try:
            found = ws.references(*pos(params.text_document.uri, params.position), inc)
        except ValueError as e:
            from pygls.exceptions import JsonRpcInvalidRequest
            raise JsonRpcInvalidRequest(str(e)) from None
        return [loc(s) for s in found]

    kinds = {"hormone": T.CompletionItemKind.Variable, "let": T.CompletionItemKind.Variable,
             "memory": T.CompletionItemKind.Variable, "param": T.CompletionItemKind.Constant,
             "input": T.CompletionItemKind.Field, "family": T.CompletionItemKind.Enum,
             "state": T.CompletionItemKind.EnumMember, "behaviour": T.CompletionItemKind.Value,
             "function": T.CompletionItemKind.Function, "keyword": T.CompletionItemKind.Keyword,
             "field": T.CompletionItemKind.Field, "type": T.CompletionItemKind.TypeParameter}

    @server.feature(T.TEXT_DOCUMENT_COMPLETION, T.CompletionOptions(trigger_characters=[".", ":"]))
    def completion(ls, params: T.CompletionParams):
        items = []
        for it in ws.completions(*pos(params.text_document.uri, params.position)):
            items.append(T.CompletionItem(
                label=it["label"], kind=kinds.get(it["kind"], T.CompletionItemKind.Text), detail=it["detail"],
                documentation=T.MarkupContent(kind=T.MarkupKind.Markdown, value=it["documentation"])
                if it["documentation"] else None, insert_text=it["insert"]))
        return T.CompletionList(is_incomplete=False, items=items)

    @server.feature(T.TEXT_DOCUMENT_SIGNATURE_HELP, T.SignatureHelpOptions(trigger_characters=["(", ","]))
    def signature_help(ls, params: T.SignatureHelpParams):
        found = ws.signature(*pos(params.text_document.uri, params.position))
        if found is None:
            return None
        sig, doc, arg = found
        first = sig.split("  |  ")[0]
        inside = first[first.index("(") + 1:first.rindex(")")] if "(" in first else ""
        names = [a.strip() for a in inside.split(",") if a.strip()]
        info = T.SignatureInformation(label=sig, documentation=doc,
                                      parameters=[T.ParameterInformation(label=a) for a in names])
        return T.SignatureHelp(signatures=[info], active_signature=0,
                               active_parameter=min(arg, max(0, len(names) - 1)))

    @server.feature(T.TEXT_DOCUMENT_PREPARE_RENAME)
    def prepare_rename(ls, params: T.PrepareRenameParams):
        path, line, col = pos(params.text_document.uri, params.position)
        hit = ws.index().at(path, line, col)
        if hit is None or hit[0].ns not in ("name", "state"):
            return None
        return rng(hit[0].span)

    @server.feature(T.TEXT_DOCUMENT_RENAME)
    def rename(ls, params: T.RenameParams):
        path, line, col = pos(params.text_document.uri, params.position)
        try:
            edits = ws.rename(path, line, col, params.new_name)
        except ValueError as e:
            from pygls.exceptions import JsonRpcInvalidRequest
            raise JsonRpcInvalidRequest(str(e)) from None
        return T.WorkspaceEdit(changes={from_fs_path(p): [T.TextEdit(range=rng(s), new_text=t) for s, t in es]
                                        for p, es in edits.items()})

    symkind = {"family": T.SymbolKind.Enum, "param": T.SymbolKind.Constant, "input": T.SymbolKind.Field,
               "hormone": T.SymbolKind.Variable, "let": T.SymbolKind.Variable, "memory": T.SymbolKind.Variable,
               "emit": T.SymbolKind.Event, "output": T.SymbolKind.Property, "states": T.SymbolKind.Namespace,
               "state": T.SymbolKind.EnumMember, "transition": T.SymbolKind.Operator,
               "initial": T.SymbolKind.Key, "entry": T.SymbolKind.Event, "import": T.SymbolKind.Module}

    @server.feature(T.TEXT_DOCUMENT_DOCUMENT_SYMBOL)
    def document_symbol(ls, params: T.DocumentSymbolParams):
        def conv(s):
            name, kind, span, nspan, kids = s
            return T.DocumentSymbol(name=name, kind=symkind[kind], range=rng(span), selection_range=rng(nspan),
                                    detail=kind, children=[conv(k) for k in kids] or None)
        return [conv(s) for s in ws.symbols(path_of(params.text_document.uri))]

    @server.feature(T.TEXT_DOCUMENT_FORMATTING)
    def formatting(ls, params: T.DocumentFormattingParams):
        path = path_of(params.text_document.uri)
        text = ws.text_of(path)
        out = ws.format(path)
        if out is None or out == text:
            return []
        n = text.split("\n")
        end = T.Position(len(n) - 1, _utf16(n[-1]))
        return [T.TextEdit(range=T.Range(T.Position(0, 0), end), new_text=out)]

    return server


# ---- framing: Content-Length headers that may be wrong ----------------------------------------
_HEADER = re.compile(rb"content-(length|type)[ \t]*:", re.I)
_JSON_OUTSIDE_STRINGS = frozenset(b" \t\r\n{}[],:-+.0123456789eEtrufalsn")
MAX_MESSAGE = 64 * 1024 * 1024


class Framer:
    """Splits the client's byte stream into JSON-RPC messages.

    The Content-Length header is read, but a message's end is where its JSON value ends (a
    bracket-and-string scan of the body), so a length that is too small or too large costs no
    message and leaves the stream in step: the next header is found where the value ends. A
    body that is not JSON is skipped up to the next header. Each event is (kind, data): ("message",
    bytes), or ("skipped", why) for the log.
    """

    def __init__(self):
        self.buf = bytearray()
        self._scan = None            # (body start, position reached, depth, in string, escaped)
        self.skipped, self.why = 0, ""

    def feed(self, data: bytes) -> list[tuple[str, object]]:
        self.buf += data
        out: list[tuple[str, object]] = []
        while True:
            ev = self._next()
            if ev is None:
                return out
            out.append(ev)

    def _resync(self, start: int, why: str):
        """Drop bytes from the buffer up to the next header at or after ``start``; the event
        for the log once a header is found (None: more data is needed to find one)."""
        buf = self.buf
        m = _HEADER.search(buf, start)
        if m is not None:
            cut = m.start()
        else:
            keep = next((k for k in range(min(15, len(buf)), 0, -1)
                         if b"content-length".startswith(bytes(buf[-k:]).lower())
                         or b"content-type".startswith(bytes(buf[-k:]).lower())), 0)
            cut = max(min(start, len(buf)), len(buf) - keep)
        del buf[:cut]
        self._scan = None
        self.skipped += cut
        self.why = self.why or why
        if m is None:
            return None
        ev = ("skipped", f"{self.why}; {self.skipped} bytes skipped up to the next header")
        self.skipped, self.why = 0, ""
        return ev

    def _next(self):
        buf = self.buf
        if self._scan is None:
            i = 0
            while i < len(buf) and buf[i] in b" \t\r\n":
                i += 1
            del buf[:i]
            if not buf:
                return None
            m = _HEADER.match(buf)
            if m is None:
                low = bytes(buf).lower()
                if len(buf) < 16 and (b"content-length".startswith(low) or b"content-type".startswith(low)):
                    return None         # the start of a header, not all here yet
                return self._resync(1, "data that is not a message header")
            if self.skipped:            # junk dropped before this header: say so once
                ev = ("skipped", f"{self.why}; {self.skipped} bytes skipped up to the next header")
                self.skipped, self.why = 0, ""
                return ev
            end = buf.find(b"\r\n\r\n")
            if end < 0:
                return self._resync(1, "a header that does not end") if len(buf) > 8192 else None
            header = bytes(buf[:end]).decode("ascii", "replace")
            lm = re.search(r"content-length[ \t]*:[ \t]*(-?\d{1,12})[ \t]*(\r\n|$)", header, re.I)
            if lm is None:
                return self._resync(1, f"a Content-Length that is not a number ({header.splitlines()[0][:60]!r})")
            self.length = int(lm.group(1))
            body = self._raw_body = end + 4
            while body < len(buf) and buf[body] in b" \t\r\n":
                body += 1
            self._scan = [body, body, 0, False, False]
        body, i, depth, in_str, esc = self._scan
        if i >= len(buf):
            return None
        if i == body and buf[i] not in b"{[":
            # A scalar (`5`, `null`, `"x"`, `true`) is a message too, answered with Invalid Request
            # (or a parse error), when its Content-Length holds it and a header or nothing follows.
            start, length = self._raw_body, self.length
            if 0 < length <= 4096:
                if len(buf) < start + length:
                    return None                 # not all here yet
                rest = start + length
                while rest < len(buf) and buf[rest] in b" \t\r\n":
                    rest += 1
                if rest == len(buf) or _HEADER.match(buf, rest):
                    msg = bytes(buf[start:start + length])
                    del buf[:start + length]
                    self._scan = None
                    return ("message", msg)
            return self._resync(body, f"a body that is not a JSON object (Content-Length {self.length})")
        n = len(buf)
        while i < n:
            c = buf[i]
            if in_str:
                if esc:
                    esc = False
                elif c == 0x5C:
                    esc = True
                elif c == 0x22:
                    in_str = False
                elif c == 0x0A:
                    return self._resync(i, "a JSON string broken off")
            elif c == 0x22:
                in_str = True
            elif c in b"{[":
                depth += 1
            elif c in b"}]":
                depth -= 1
                if depth == 0:
                    i += 1
                    msg = bytes(buf[body:i])
                    declared = self.length
                    del buf[:i]
                    self._scan = None
                    if len(msg) != declared:
                        return ("message", msg, f"Content-Length was {declared} but the message has "
                                                f"{len(msg)} bytes; it was read as sent")
                    return ("message", msg)
            elif c not in _JSON_OUTSIDE_STRINGS:
                return self._resync(i, f"a message broken off after {i - body} bytes (Content-Length "
                                       f"{self.length})")
            i += 1
            if i - body > MAX_MESSAGE:
                return self._resync(i, f"a message over {MAX_MESSAGE} bytes")
        self._scan = [body, i, depth, in_str, esc]
        return None


def _dispatch(server, body: bytes, log) -> None:
    """Hand one message to pygls; answer a request whose parameters do not fit the protocol
    (a position of -1 or 2^31, a wrong type) with InvalidParams, and one that is not JSON
    with a parse error, instead of dropping it."""
    import json
    from lsprotocol.types import ResponseError
    proto = server.protocol
    try:
        raw = json.loads(body)
    except ValueError as e:
        log(f"a message that is not JSON ({e}); answered with a parse error")
        proto._send_response(None, error=ResponseError(code=-32700, message=f"parse error: {e}"))
        return
    problem, rid = _envelope_problem(raw)
    if problem is not None:
        log(f"an invalid message ({problem}); answered with Invalid Request")
        proto._send_response(rid, error=ResponseError(code=-32600, message=f"invalid request: {problem}"))
        return
    if "method" not in raw:                 # a response to a request of this server's: pygls matches it
        if rid is None or not ("result" in raw or "error" in raw):
            log("ignored a response without an id or without a result or an error")
            return
    elif "id" in raw and raw.get("params") is not None and not isinstance(raw["params"], (dict, list)):
        proto._send_response(rid, error=ResponseError(
            code=-32602, message=f"invalid parameters for {raw['method'][:100]}: params must be an object or an "
                                 f"array, got {type(raw['params']).__name__}"))
        return
    elif raw.get("params") is not None and not isinstance(raw["params"], (dict, list)):
        # (null is taken as no params: editors send `"params": null` with shutdown and exit)
        log(f"ignored a {raw['method']:.60} notification whose params are a {type(raw['params']).__name__}")
        return
    bad = _bad_position(raw.get("params")) if "method" in raw else None
    if bad is not None:
        if "id" in raw:
            proto._send_response(rid, error=ResponseError(
                code=-32602, message=f"invalid parameters for {raw['method'][:100]}: {bad}"))
        log(f"ignored a {raw['method']:.60} with invalid parameters: {bad}")
        return
    method = raw.get("method")
    if method in ("textDocument/didChange", "textDocument/didClose", "textDocument/didOpen", "textDocument/didSave"):
        doc = raw.get("params", {}).get("textDocument") if isinstance(raw.get("params"), dict) else None
        u = doc.get("uri") if isinstance(doc, dict) else None
        if not (isinstance(u, str) and u.startswith("file:") and "%00" not in u):
            log(f"ignored {method} for {str(u)[:100]!r}: not a file URI")
            return
        if method != "textDocument/didOpen" and u not in server.workspace.text_documents:
            log(f"ignored {method} for {u[:200]}: the document is not open")
            return
    try:
        message = json.loads(body, object_hook=proto.structure_message)
    except Exception as e:
        cause = e.__cause__ or e
        detail = _validation_text(cause)
        rid = raw.get("id")
        if "method" in raw and isinstance(rid, (int, str)) and not isinstance(rid, bool):
            proto._send_response(rid, error=ResponseError(
                code=-32602, message=f"invalid parameters for {raw.get('method')}: {detail}"))
        log(f"ignored a {raw.get('method', 'message')!s:.60} with invalid parameters: {detail}")
        return
    proto.handle_message(message)


def _envelope_problem(raw) -> tuple[str | None, object]:
    """What makes ``raw`` not a JSON-RPC 2.0 request, notification or response (None if
    nothing), and the id to answer with (null where the id itself is missing or wrong, as
    the JSON-RPC specification says). The language server protocol has no batches: an array
    is an invalid request too."""
    if isinstance(raw, list):
        return "a batch (a JSON array) is not part of the language server protocol; send one object a message", None
    if not isinstance(raw, dict):
        return f"a message must be a JSON object, not {'null' if raw is None else type(raw).__name__}", None
    rid = raw.get("id")
    if "id" in raw and (isinstance(rid, bool) or not isinstance(rid, (int, str)) and rid is not None):
        return f"the id must be an integer or a string, not {type(rid).__name__}", None
    if isinstance(rid, int) and not -2 ** 31 <= rid < 2 ** 31:
        return f"the id {rid} is not a 32-bit integer", None
    if raw.get("jsonrpc") != "2.0":
        got = "missing" if "jsonrpc" not in raw else _json_text(raw["jsonrpc"])
        return f"'jsonrpc' must be \"2.0\" ({got})", rid
    if "method" in raw:
        if not isinstance(raw["method"], str):
            return f"the method must be a string, not {type(raw['method']).__name__}", rid
    elif not ("result" in raw or "error" in raw):
        return "a message needs a method (a request or notification) or a result or an error (a response)", rid
    return None, rid


def _bad_position(params, depth: int = 0) -> str | None:
    """What is wrong with a position (``{"line", "character"}``, also a range's start and end) in
    ``params``: each must be a whole number (pygls' converter would read 1.5 as 1, true as 1 and
    "3" as 3). None if nothing is."""
    if depth > 8:
        return None
    if isinstance(params, dict):
        if "line" in params and "character" in params:
            for k in ("line", "character"):
                v = params[k]
                whole = (isinstance(v, int) and not isinstance(v, bool)) or (isinstance(v, float) and v.is_integer())
                if not whole:
                    return f"a position's {k} must be a whole number, got {_json_text(v)}"
        for v in params.values():
            if isinstance(v, (dict, list)):
                bad = _bad_position(v, depth + 1)
                if bad:
                    return bad
    elif isinstance(params, list):
        for v in params[:1000]:
            if isinstance(v, (dict, list)):
                bad = _bad_position(v, depth + 1)
                if bad:
                    return bad
    return None


def _json_text(v) -> str:
    import json
    return json.dumps(v)[:60]


def _validation_text(e: BaseException) -> str:
    parts = []

    def walk(x):
        subs = getattr(x, "exceptions", None)
        if subs:
            for s in subs:
                walk(s)
        else:
            parts.append(str(x))
    walk(e)
    text = "; ".join(p for p in parts if p)[:300]
    return text or type(e).__name__


def _quiet_pygls_logging() -> None:
    """pygls logs a bad request (a position of -1, a parameter of the wrong type) with a
    traceback, although it is answered with an error: an editor's log shows one line for it.
    Tracebacks stay for what is not a protocol error (a handler that raised)."""
    import logging
    import sys

    from pygls.exceptions import JsonRpcException, JsonRpcInternalError

    class OneLine(logging.Formatter):
        def format(self, record):
            exc = record.exc_info[1] if record.exc_info else None
            protocol_error = isinstance(exc, JsonRpcException) and not isinstance(exc, JsonRpcInternalError)
            head = f"endocrine lsp: {record.levelname.lower()}: {record.getMessage().split(chr(10))[0]}"
            if exc is not None and protocol_error:
                return f"{head} ({type(exc).__name__}: {str(exc).split(chr(10))[0][:200]})"
            if "Unable to deserialize message" in record.getMessage():
                return head + " (answered with InvalidParams)"
            return super().format(record) if exc is not None else head

    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(OneLine())
    log = logging.getLogger("pygls")
    log.handlers[:] = [handler]
    log.setLevel(logging.WARNING)
    log.propagate = False


def serve(stdin=None, stdout=None) -> None:
    """Run the server on stdin/stdout until the client says exit (or closes the stream).

    The framing is this module's (:class:`Framer`), not pygls': a wrong Content-Length is
    logged (stderr and window/logMessage) and the stream stays in step."""
    import asyncio
    import sys
    import threading

    from lsprotocol import types as T
    from pygls.io_ import StdoutWriter

    _quiet_pygls_logging()
    server = make_server()
    stdin = stdin or sys.stdin.buffer
    stdout = stdout or sys.stdout.buffer
    server._stop_event = threading.Event()
    server.protocol.set_writer(StdoutWriter(stdout))

    def log(text: str):
        print(f"endocrine lsp: {text}", file=sys.stderr, flush=True)
        try:
            server.window_log_message(T.LogMessageParams(type=T.MessageType.Warning, message=f"endocrine lsp: {text}"))
        except Exception:
            pass

    def read_some() -> bytes:
        read1 = getattr(stdin, "read1", None)
        return read1(65536) if read1 is not None else os.read(stdin.fileno(), 65536)

    async def loop():
        framer = Framer()
        ev_loop = asyncio.get_running_loop()
        chunks: asyncio.Queue = asyncio.Queue()

        def reader():                   # a daemon thread: a blocked read never holds up the exit
            while True:
                try:
                    data = read_some()
                except (OSError, ValueError):
                    data = b""
                ev_loop.call_soon_threadsafe(chunks.put_nowait, data)
                if not data:
                    return

        threading.Thread(target=reader, daemon=True, name="endocrine-lsp-stdin").start()
        while not server._stop_event.is_set():
            data = await chunks.get()
            if not data:
                if framer.buf.strip():
                    log(f"the client closed the stream in the middle of a message ({len(framer.buf)} bytes); "
                        "exiting")
                break
            for ev in framer.feed(data):
                if ev[0] == "skipped":
                    log(f"bad framing: {ev[1]}")
                    continue
                if len(ev) > 2:
                    log(f"bad framing: {ev[2]}")
                try:
                    _dispatch(server, ev[1], log)
                except Exception as e:       # never let one message end the server
                    log(f"a message could not be handled: {type(e).__name__}: {e}")

    try:
        asyncio.run(loop())
    except BrokenPipeError:
        print("endocrine lsp: the connection to the editor is lost; exiting", file=sys.stderr)
    except KeyboardInterrupt:
        pass
    finally:
        server.shutdown()
