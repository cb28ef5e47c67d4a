"""The front end, top to bottom: read -> parse -> lower -> resolve -> IR -> graph -> checks.

>>> res = check_text('''model m host foraging
... input avoiding: bool
... hormone a in 0..250 { decay 0.999 stimulus 0.2 * avoidng }''')
>>> [(d.code, d.span.line, d.span.col, d.hint) for d in res.errors]
[('E104', 3, 50, "did you mean 'avoiding'?")]
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import networkx as nx

from endocrine.lang import ir
from endocrine._gc import few_collections
from endocrine.lang.analysis import Analysis, analyse
from endocrine.lang.checks import CheckContext, run_checks
from endocrine.lang.diagnostics import Diagnostic, Span, has_errors, sort_diagnostics, too_deep
from endocrine.lang.graph import build_graph
from endocrine.lang.profiles import Profile, ProfileError, load_profile
from endocrine.lang.loader import Loader
from endocrine.lang.resolve import resolve

if TYPE_CHECKING:
    from endocrine.lang.drawing import ModelGraph


@dataclass
class CheckResult:
    path: str
    model: ir.Model | None
    diagnostics: list[Diagnostic]
    sources: dict[str, str] = field(default_factory=dict)
    graph: nx.DiGraph | None = None
    profile: Profile | None = None
    analysis: Analysis | None = None

    @property
    def ok(self) -> bool:
        return self.model is not None and not has_errors(self.diagnostics)

    @property
    def errors(self) -> list[Diagnostic]:
        return [d for d in self.diagnostics if d.severity == "error"]

    @property
    def warnings(self) -> list[Diagnostic]:
        return [d for d in self.diagnostics if d.severity != "error"]

    @property
    def state_names(self) -> list[str]:
        return [s.name for s in self.model.states] if self.model else []

    @property
    def hormone_names(self) -> list[str]:
        return [h.name for h in self.model.hormones] if self.model else []

    def report(self) -> str:
        """Every diagnostic rendered as ``endocrine check`` prints it (no colour)."""
        from endocrine.lang.diagnostics import render
        return "\n".join(render(d, self.sources) for d in self.diagnostics)

    def draw(self, params: bool = False):
        """The model's graph (:class:`endocrine.ModelGraph`; drawn inline in a notebook)."""
        return draw_model(self, params)

    def explain(self) -> str:
        """The static analysis of every hormone as a table (``endocrine check --explain``)."""
        from endocrine.lang.explain import explain_table
        if self.model is None or self.analysis is None:
            raise ValueError(f"{self.path} could not be analysed (it has errors)")
        return explain_table(self)

    def __repr__(self) -> str:
        e, w = len(self.errors), len(self.warnings)
        counts = f"{e} error{'s' if e != 1 else ''}, {w} warning{'s' if w != 1 else ''}"
        if self.model is None:
            return f"<CheckResult {self.path}: {counts}; no model>"
        m = self.model
        return (f"<CheckResult {self.path}: {'ok' if self.ok else 'errors'} ({counts}); model {m.name}"
                f"{' for host ' + m.host if m.host else ''}: hormones {', '.join(self.hormone_names) or '-'}; "
                f"states {', '.join(self.state_names) or '-'}>")


def check_file(path: str | Path, display: str | None = None, search_path=()) -> CheckResult:
    """Check one model file and everything it imports. Imports are looked up relative to the
    importing file, then in ``search_path`` and ``$ENDO_PATH``."""
    loader = Loader(search_path)
    name = display or str(path)
    with few_collections():
        try:
            merged = loader.load_path(Path(path), name)
        except RecursionError:
            return CheckResult(name, None, [too_deep(_file_span(name))], loader.sources)
        return _finish(name, loader, merged)


def check_text(text: str, name: str = "<string>", base_dir: str | Path = ".", search_path=()) -> CheckResult:
    """Check model text (imports are relative to ``base_dir``, then ``search_path``, ``$ENDO_PATH``)."""
    loader = Loader(search_path)
    with few_collections():
        merged = loader.load_text(text, name, Path(base_dir))
        return _finish(name, loader, merged)


def check_bytes(data: bytes, name: str = "<bytes>", base_dir: str | Path = ".", search_path=()) -> CheckResult:
    """Check the bytes of a model file as :func:`check_file` reads them (size, NUL bytes,
    UTF-8 first); imports are relative to ``base_dir``."""
    from endocrine.lang.source import decode_source
    loader = Loader(search_path)
    src, d = decode_source(data, name)
    loader.diags += d
    with few_collections():
        merged = loader._load_source(src, Path(base_dir), (), None) if src else None
        return _finish(name, loader, merged)


def _finish(name: str, loader: Loader, merged) -> CheckResult:
    diags = list(loader.diags)
    if merged is None:
        return CheckResult(name, None, sort_diagnostics(diags), loader.sources)
    try:
        model, d = resolve(merged)
        diags += d
        graph = build_graph(model)
        profile, perr = None, None
        if model.host:
            try:
                profile = load_profile(model.host)
            except ProfileError as e:
                perr = str(e)
        analysis = analyse(model, profile)
        spans = {n: d.decl.behaviour_span for n, d in merged.states.items()
                 if getattr(d.decl, "behaviour_span", None) is not None}
        diags += run_checks(CheckContext(model, graph, profile, perr, analysis, spans))
    except RecursionError:
        diags.append(too_deep(_file_span(name)))
        return CheckResult(name, None, sort_diagnostics(diags), loader.sources)
    if loader.broken:
        diags = _without_cascades(diags, loader)
    return CheckResult(name, model, sort_diagnostics(diags), loader.sources, graph, profile, analysis)


# With syntax errors, the broken items are missing from the model: findings about what is
# absent (an unread hormone, an unreachable state, a threshold a missing stimulus would reach,
# a name only a broken item defines) would be
# echoes of the syntax errors, not news, so they are left out until the syntax is fixed.
_ABSENCE = {"W601", "W602", "W603", "W604", "W605", "E506"}
_NAME_CODES = {"E104", "E106", "E107", "E108"}


def _span_text(sources: dict[str, str], span: Span, split: dict | None = None) -> str:
    split = {} if split is None else split
    if span.file not in split:          # one split per file, not one per diagnostic
        split[span.file] = sources.get(span.file, "").split("\n")
    lines = split[span.file]
    if span.line != span.end_line or not 1 <= span.line <= len(lines):
        return ""
    return lines[span.line - 1][span.col - 1:span.end_col - 1]


def _without_cascades(diags: list[Diagnostic], loader) -> list[Diagnostic]:
    names = set().union(*(p.broken_names for p in loader.broken.values()))
    out, split = [], {}
    for d in diags:
        if d.code in _ABSENCE:
            continue
        if d.code in _NAME_CODES and d.span is not None and _span_text(loader.sources, d.span, split) in names:
            continue
        out.append(d)
    return out


def _file_span(name: str) -> Span:
    return Span(file=name, line=1, col=1, end_line=1, end_col=2)


def load_model(path: str | Path) -> ir.Model:
    """The IR of a model that checks without errors; ValueError with the rendered errors otherwise."""
    res = check_file(path)
    if not res.ok:
        from endocrine.lang.diagnostics import render
        raise ValueError("\n".join(render(d, res.sources) for d in res.errors) or f"cannot load {path}")
    return res.model


def draw_model(model, params: bool = False) -> "ModelGraph":
    """The :class:`ModelGraph` of a model: a .endo path, a :class:`~endocrine.CheckResult`, a
    :class:`~endocrine.Controller` or an IR model (``endocrine.draw`` is this function).
    ``params`` also draws the parameters."""
    from endocrine.lang.drawing import ModelGraph
    from endocrine.lang.graph import build_graph
    sources = None
    if not isinstance(model, (CheckResult, ir.Model)) and not (hasattr(model, "model") and
                                                            isinstance(getattr(model, "model"), ir.Model)):
        model = check_file(model)            # a path: checked, so that the guards keep their text
    if isinstance(model, CheckResult):
        if not model.ok:
            from endocrine.lang.diagnostics import render
            raise ValueError("\n".join(render(d, model.sources) for d in model.errors) or
                             f"{model.path} has errors; fix them to draw it")
        m, sources = model.model, model.sources
    elif isinstance(model, ir.Model):
        m = model
    else:                                    # a Controller
        m = model.model
    title = f"{m.name}: {m.doc or ''}".strip(": ")
    return ModelGraph(build_graph(m), m.name, title, params, m, sources)
