"""The front end, top to bottom: read -> parse -> lower -> resolve -> IR -> graph -> checks.

>>> res = check_text('''model m host foraging
... input avoiding: bool
... hormone a in 0..250 { decay 0.999 stimulus 0.2 * avoidng }''')
>>> [(d.code, d.span.line, d.hint) for d in res.diagnostics]
[('E104', 3, "did you mean 'avoiding'?"), ('W603', 3, 'use it in a guard, a stimulus, an output or an emit, or remove it')]
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import networkx as nx

from . import ir
from .analysis import Analysis, analyse
from .checks import CheckContext, run_checks
from .diagnostics import Diagnostic, has_errors, sort_diagnostics
from .graph import build_graph
from .profiles import Profile, ProfileError, load_profile
from .resolve import Loader, resolve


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


def check_file(path: str | Path, display: str | None = None) -> CheckResult:
    """Check one model file and everything it imports."""
    loader = Loader()
    name = display or str(path)
    try:
        merged = loader.load_path(Path(path), name)
    except RecursionError:
        from .diagnostics import Diagnostic as _D
        return CheckResult(name, None, [_D.make("E007", "the model is nested too deeply to process", None)],
                           loader.sources)
    return _finish(name, loader, merged)


def check_text(text: str, name: str = "<string>", base_dir: str | Path = ".") -> CheckResult:
    """Check model text (imports are relative to ``base_dir``)."""
    loader = Loader()
    merged = loader.load_text(text, name, Path(base_dir))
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
        diags += run_checks(CheckContext(model, graph, profile, perr, analysis))
    except RecursionError:
        diags.append(Diagnostic.make("E007", "the model is nested too deeply to process", None,
                                     hint="name intermediate values with 'let'"))
        return CheckResult(name, None, sort_diagnostics(diags), loader.sources)
    return CheckResult(name, model, sort_diagnostics(diags), loader.sources, graph, profile, analysis)


def load_model(path: str | Path) -> ir.Model:
    """The IR of a model that checks without errors; ValueError with the rendered errors otherwise."""
    res = check_file(path)
    if not res.ok:
        from .diagnostics import render
        raise ValueError("\n".join(render(d, res.sources) for d in res.errors) or f"cannot load {path}")
    return res.model
