"""Stage 3a: loading modules: a file's imports read (relative to the importing file, then the
search path), cycles and depth refused, and every definition merged into one namespace with the
composition rules of docs/language.md ("Composition"): :class:`Loader` -> :class:`Merged`.

Stage 3b, names and types (:mod:`endocrine.lang.resolve`), turns the merged definitions into
the IR.

Composition rules (docs/language.md, "Composition"):

* ``import "path.endo"`` brings every definition of that module (and of its imports) into
  the importing file's namespace; the path is relative to the importing file.
* Two imported modules may both define the same input, parameter, family or state only if
  the definitions are identical (then they are one). Anything else defined twice - two
  hormones, two outputs, two guards for the same transition, two initial states - is a
  conflict (E303/E304) unless the importing file resolves it by writing its own definition
  with ``override``.
* A definition in the importing file that replaces an imported one must say ``override``
  (otherwise E101); ``override`` of nothing is E305.
* Transitions are tried in order: imported modules' first (in import order), then the file's
  own. The first whose guard holds fires.
"""
from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from endocrine.lang import syntax as S
from endocrine.lang.diagnostics import Diagnostic, Span
from endocrine.lang.lower import parse_and_lower
from endocrine.lang.parse import ParseResult
from endocrine.lang.source import Source, read_source

MAX_IMPORT_DEPTH = 32
MODULE_SUFFIX = ".endo"


def search_path(extra=()) -> list[Path]:
    """Folders an import is looked up in after the importing file's own folder: ``extra``
    (``--path``), then ``$ENDO_PATH`` (separated like ``PATH``)."""
    env = os.environ.get("ENDO_PATH", "")
    return [Path(x) for x in extra] + [Path(x) for x in env.split(os.pathsep) if x.strip()]


def _short(text: str, n: int = 60) -> str:
    text = text.encode("unicode_escape").decode("ascii")
    return text if len(text) <= n else text[:n] + "..."


# ---- loading and merging modules ---------------------------------------------------------
@dataclass
class Def:
    kind: str            # family param input hormone let memory emit output state
    name: str
    decl: Any
    file: str
    owner: Any = None    # for an entry action: the EntryBlock holding the assignment

    @property
    def span(self) -> Span:
        return getattr(self.decl, "name_span", None) or self.decl.span


@dataclass
class Merged:
    """The definitions one file sees: its own plus everything it imports."""
    file: str
    module: S.Module
    host: str | None = None
    host_span: Span | None = None
    names: dict[str, Def] = field(default_factory=dict)
    emits: dict[str, Def] = field(default_factory=dict)
    outputs: dict[str, Def] = field(default_factory=dict)
    states: dict[str, Def] = field(default_factory=dict)
    initial: Def | None = None
    transitions: dict[tuple[str, str], Def] = field(default_factory=dict)
    entries: dict[tuple[str, str], Def] = field(default_factory=dict)
    files: list[str] = field(default_factory=list)
    sources: dict[str, str] = field(default_factory=dict)
    tick: Any = None     # the S.TickDecl in force: the file's own, else its imports' (one length)


def _shape(x):
    """A comparable form of a syntax node without its spans (for 'identical definition')."""
    if dataclasses.is_dataclass(x):
        return (type(x).__name__,) + tuple(_shape(getattr(x, f.name)) for f in dataclasses.fields(x)
                                           if "span" not in f.name and f.name not in ("override", "doc"))
    if isinstance(x, tuple):
        return tuple(_shape(v) for v in x)
    return x


MERGEABLE = {"input", "param", "family", "state", "transition"}


class Loader:
    def __init__(self, path=(), overlay: dict[str, str] | None = None):
        self.search = search_path(path)
        # overlay: text to use instead of a file's contents, by real path (an editor's unsaved buffers)
        self.overlay = {os.path.realpath(k): v for k, v in (overlay or {}).items()}
        self.diags: list[Diagnostic] = []
        self.cache: dict[str, Merged | None] = {}
        self.sources: dict[str, str] = {}
        self.broken: dict[str, ParseResult] = {}   # files with syntax errors: what was skipped
        self.modules: dict[str, S.Module] = {}     # every file's syntax tree, by its display name

    def load_text(self, text: str, display: str, base_dir: Path) -> Merged | None:
        from endocrine.lang.source import decode_source
        src, d = decode_source(text.encode("utf-8", "surrogatepass"), display)
        self.diags += d
        return self._load_source(src, base_dir, (), None) if src else None

    def load_path(self, path: Path, display: str, stack: tuple[str, ...] = (),
                  import_span: Span | None = None) -> Merged | None:
        key = os.path.realpath(path)
        if key in stack:
            chain = " -> ".join(Path(s).name for s in stack[stack.index(key):] + (key,))
            self.diags.append(Diagnostic.make(
                "E302", f"import cycle: {chain}" if len(stack) > 1 or stack[-1] != key else
                "the file imports itself", import_span, hint="remove the import that closes the cycle"))
            return None
        if key in self.cache:
            return self.cache[key]
        if len(stack) > MAX_IMPORT_DEPTH:
            self.diags.append(Diagnostic.make(
                "E307", f"imports nested more than {MAX_IMPORT_DEPTH} deep (a chain of modules, each "
                "importing the next)", import_span, hint="import the modules from one file instead"))
            return None
        if key in self.overlay:
            from endocrine.lang.source import decode_source
            src, d = decode_source(self.overlay[key].encode("utf-8", "surrogatepass"), display)
        else:
            src, d = read_source(path, display)
        if d:
            if import_span is not None and d[0].code == "E004" and not Path(path).exists():
                d = []
            self.diags += d
        if src is None:
            return None
        merged = self._load_source(src, Path(path).resolve().parent, stack + (key,), key)
        self.cache[key] = merged
        return merged

    def _load_source(self, src: Source, base_dir: Path, stack: tuple[str, ...], key: str | None) -> Merged | None:
        self.sources[src.path] = src.text
        parsed, module, d = parse_and_lower(src)
        self.diags += parsed.diagnostics
        if parsed.diagnostics:
            self.broken[src.path] = parsed
        self.diags += d
        if module is None:
            return None
        self.modules[src.path] = module
        if key is None:
            key = os.path.realpath(base_dir / Path(src.path).name)
            stack = stack + (key,)
        return self._merge_module(module, base_dir, stack)

    # -- merging --
    def _merge_module(self, module: S.Module, base_dir: Path, stack: tuple[str, ...]) -> Merged:
        acc = Merged(file=module.file, module=module, host=module.host, host_span=module.host_span)
        acc.files.append(module.file)
        conflicts: dict[tuple[str, str], tuple[Def, Def]] = {}
        child_hosts: list[tuple[str, Span | None, str]] = []
        child_ticks: list[S.TickDecl] = []
        for item in module.items:
            if not isinstance(item, S.Import):
                continue
            target = self.find_module(item, base_dir)
            if target is None:
                continue
            child = self.load_path(target, _display(target, module.file, item.path), stack, item.span)
            if child is None:
                continue
            if child.host:
                child_hosts.append((child.host, child.host_span, child.file))
            if child.tick is not None:
                child_ticks.append(child.tick)
            for f in child.files:
                if f not in acc.files:
                    acc.files.append(f)
            for table in ("names", "emits", "outputs", "states", "transitions", "entries"):
                mine, theirs = getattr(acc, table), getattr(child, table)
                for key, d in theirs.items():
                    old = mine.get(key)
                    if old is None or old.decl is d.decl:
                        mine[key] = d
                    elif d.kind in MERGEABLE and old.kind == d.kind and _shape(old.decl) == _shape(d.decl):
                        pass
                    else:
                        conflicts[(table, key if isinstance(key, str) else repr(key))] = (old, d)
            if child.initial is not None:
                old = acc.initial
                if old is None or old.decl is child.initial.decl or old.decl.state == child.initial.decl.state:
                    acc.initial = old or child.initial
                else:
                    conflicts[("initial", "initial")] = (old, child.initial)
        own_ticks = [i for i in module.items if isinstance(i, S.TickDecl)]
        for extra in own_ticks[1:]:
            self.diags.append(Diagnostic.make("E101", "the tick length is declared twice", extra.span,
                                              notes=[f"first at {own_ticks[0].span}"]))
        if own_ticks:
            acc.tick = own_ticks[0]
        else:
            for t in child_ticks:
                if acc.tick is None:
                    acc.tick = t
                elif t.seconds != acc.tick.seconds:
                    self.diags.append(Diagnostic.make(
                        "E303", f"the tick length is {acc.tick.text} s in {acc.tick.span.file} but {t.text} s in "
                        f"{t.span.file}", module.name_span,
                        hint=f"declare the tick this model runs with in {module.file}: tick {acc.tick.text} s"))
                    break
        if not module.host and len({h for h, _, _ in child_hosts}) > 1:
            (h1, _, f1), (h2, _, f2) = child_hosts[0], next(c for c in child_hosts if c[0] != child_hosts[0][0])
            self.diags.append(Diagnostic.make(
                "E306", f"imported modules need different hosts ('{h1}' in {f1}, '{h2}' in {f2})",
                module.name_span, hint="name the host this model runs on: model NAME host PROFILE"))
        elif not module.host and child_hosts:
            acc.host, acc.host_span = child_hosts[0][0], child_hosts[0][1]
        resolved: set[tuple[str, str]] = set()
        self._own_definitions(module, acc, resolved)
        for key, (a, b) in conflicts.items():
            if key in resolved:
                continue
            table, name = key
            if table == "transitions":
                self.diags.append(Diagnostic.make(
                    "E304", f"transition {b.decl.src} -> {b.decl.dst} is defined by two imported modules "
                    "with different guards", b.decl.span,
                    notes=[f"also defined at {a.decl.span}", f"both imported by {module.file}"],
                    hint=f"write 'override {b.decl.src} -> {b.decl.dst} when ...' in {module.file}"))
            else:
                what = {"initial": "the initial state"}.get(table, f"'{name}'")
                self.diags.append(Diagnostic.make(
                    "E303", f"{what} is defined differently by two imported modules", b.span,
                    notes=[f"also defined at {a.span}", f"both imported by {module.file}"],
                    hint=f"define it in {module.file} with 'override' to say which one applies"))
        return acc

    def find_module(self, item: S.Import, base_dir: Path) -> Path | None:
        """The file an import names, or None after an E301. Only ``.endo`` files are read (so no
        other file's content ever reaches a diagnostic), found relative to the importing file's
        folder, then to each folder of the search path (``--path``, ``$ENDO_PATH``)."""
        raw = item.path

        def fail(msg, hint):
            self.diags.append(Diagnostic.make("E301", msg, item.span, hint=hint))
            return None

        where = "paths are relative to the importing file's folder, or to a folder on ENDO_PATH / --path"
        if not raw.strip():
            return fail("an import needs the path of a module", where)
        if not raw.endswith(MODULE_SUFFIX):
            hint = "import a .endo file, not a folder" if raw.rstrip("/\\") in (".", "..", "") or \
                raw.endswith(("/", "\\")) else "modules are .endo files"
            return fail(f"cannot import '{_short(raw)}': only {MODULE_SUFFIX} files can be imported", hint)
        if Path(raw).is_absolute():
            return fail(f"cannot import '{_short(raw)}': an import is a relative path", where)
        folder_seen = False
        for root in [base_dir] + self.search:
            cand = root / raw
            try:
                if cand.is_file() or os.path.realpath(cand) in self.overlay:
                    real = os.path.realpath(cand)
                    if not real.endswith(MODULE_SUFFIX):
                        return fail(f"cannot import '{_short(raw)}': it links to a file that is not a "
                                    f"{MODULE_SUFFIX} file", "modules are .endo files")
                    return cand
                folder_seen |= cand.is_dir()
            except (OSError, ValueError) as e:
                why = getattr(e, "strerror", None) or str(e)
                return fail(f"cannot import '{_short(raw)}': {why}", "shorten the path")
        return fail(f"cannot find module '{_short(raw)}'",
                    "import a .endo file, not a folder" if folder_seen else where)

    def _own_definitions(self, module: S.Module, acc: Merged, resolved: set) -> None:
        own_seen: dict[tuple[str, Any], Def] = {}

        def put(table: str, key, d: Def, override: bool):
            tab = getattr(acc, table) if table != "initial" else None
            ckey = (table, key if isinstance(key, str) else repr(key))
            if (table, key) in own_seen:
                first = own_seen[(table, key)]
                self.diags.append(Diagnostic.make(
                    "E101", f"'{_keyname(key)}' is defined twice", d.span,
                    notes=[f"first defined at {first.span}"], hint="rename one of them or remove it"))
                return
            own_seen[(table, key)] = d
            old = acc.initial if table == "initial" else tab.get(key)
            if old is not None and not override:
                if table == "transitions":
                    self.diags.append(Diagnostic.make(
                        "E304", f"transition {key[0]} -> {key[1]} is already defined by an imported module",
                        d.decl.span, notes=[f"imported from {old.decl.span}"],
                        hint=f"write 'override {key[0]} -> {key[1]} when ...' to replace it"))
                    return
                if table in ("names", "states") and old.kind == d.kind and d.kind in MERGEABLE \
                        and _shape(old.decl) == _shape(d.decl):
                    return  # restating an identical input / parameter / state is harmless
                self.diags.append(Diagnostic.make(
                    "E101", f"'{_keyname(key)}' is already defined by an imported module", d.span,
                    notes=[f"imported from {old.span}"],
                    hint="write 'override' before the definition to replace the imported one, or rename it"))
                return
            if old is None and override:
                self.diags.append(Diagnostic.make(
                    "E305", f"'override' of '{_keyname(key)}', which no imported module defines", d.span,
                    hint="remove 'override'"))
            resolved.add(ckey)
            if table == "initial":
                acc.initial = d
            else:
                tab[key] = d

        for item in module.items:
            if isinstance(item, S.FamilyDecl):
                put("names", item.name, Def("family", item.name, item, module.file), False)
            elif isinstance(item, S.ParamDecl):
                put("names", item.name, Def("param", item.name, item, module.file), item.override)
            elif isinstance(item, S.InputDecl):
                put("names", item.name, Def("input", item.name, item, module.file), False)
            elif isinstance(item, S.HormoneDecl):
                put("names", item.name, Def("hormone", item.name, item, module.file), item.override)
            elif isinstance(item, S.LetDecl):
                put("names", item.name, Def("let", item.name, item, module.file), item.override)
            elif isinstance(item, S.MemoryDecl):
                put("names", item.name, Def("memory", item.name, item, module.file), item.override)
            elif isinstance(item, S.EmitDecl):
                put("emits", item.name, Def("emit", item.name, item, module.file), item.override)
            elif isinstance(item, S.OutputDecl):
                put("outputs", item.name, Def("output", item.name, item, module.file), item.override)
            elif isinstance(item, S.StatesBlock):
                for st in item.states:
                    put("states", st.name, Def("state", st.name, st, module.file), st.override)
            elif isinstance(item, S.InitialDecl):
                put("initial", "initial", Def("initial", "initial", item, module.file), item.override)
            elif isinstance(item, S.Transition):
                put("transitions", (item.src, item.dst), Def("transition", f"{item.src}->{item.dst}", item,
                                                             module.file), item.override)
            elif isinstance(item, S.EntryBlock):
                for a in item.assignments:
                    put("entries", (item.state, a.name), Def("entry", a.name, a, module.file, item), False)


def _keyname(key) -> str:
    if isinstance(key, tuple):
        return f"{key[0]} -> {key[1]}" if len(key) == 2 else str(key)
    return key


def _display(target: Path, importer: str, rel: str) -> str:
    base = Path(importer).parent
    return str(base / rel) if not Path(rel).is_absolute() else rel
