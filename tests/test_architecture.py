"""The layers of docs/architecture.md hold: every import (top-level or inside a function) runs
down the table, every module is placed, private names stay inside their layer, and no module
imports itself round a cycle."""
import ast
import re
from pathlib import Path

import networkx as nx
import pytest

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "architecture.md"


def layer_table(text: str) -> tuple[dict[str, str], dict[str, set[str]]]:
    """(module or package prefix -> layer, layer -> the layers it may import) from the doc's table."""
    block = re.search(r"<!-- layers.*?-->(.*?)<!-- /layers -->", text, re.S)
    assert block, "docs/architecture.md has no <!-- layers --> table"
    where, allowed = {}, {}
    for line in block.group(1).splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 3 or cells[0] in ("layer", "") or set(cells[0]) <= {"-"}:
            continue
        name, mods, may = cells
        for m in re.findall(r"`([\w.]+)`", mods):
            where[m] = name
        allowed[name] = {x.strip() for x in may.split(",") if x.strip()}
    return where, allowed


def exceptions(text: str) -> set[tuple[str, str]]:
    """The (importer, imported) pairs the doc allows by name."""
    block = re.search(r"<!-- exceptions -->(.*?)<!-- /exceptions -->", text, re.S)
    return set(re.findall(r"^- `([\w.]+)` -> `([\w.]+)`", block.group(1), re.M)) if block else set()


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[0] == "sim":                      # the repository's sim/ installs as endocrine.sim
        parts = ["endocrine"] + parts
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def layer_of(module: str, where: dict[str, str]) -> str | None:
    best = None
    for prefix in where:
        if (module == prefix or module.startswith(prefix + ".")) and (best is None or len(prefix) > len(best)):
            best = prefix
    if best == "endocrine" and module != "endocrine":
        return None                            # a module at endocrine's root the table does not name
    return where[best] if best else None


def imports_of(source: str, me: str, modules: set[str]):
    """(imported module, names, line, at top level) for every endocrine import in a module."""
    tree = ast.parse(source)
    top = {id(n) for n in tree.body}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:                     # relative: resolve against this module's package
                base = me.split(".") if f"{me}.__init__" in modules else me.split(".")[:-1]
                base = base[: len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if not mod.startswith("endocrine"):
                continue
            names = [a.name for a in node.names]
            subs = [f"{mod}.{n}" for n in names if f"{mod}.{n}" in modules]
            for target in subs or [mod]:
                yield target, [n for n in names if f"{mod}.{n}" not in modules], node.lineno, id(node) in top
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("endocrine"):
                    yield a.name, [], node.lineno, id(node) in top


def violations(files: dict[str, tuple[str, str]], where, allowed, allowed_pairs=frozenset()) -> list[str]:
    """Every import that breaks the table; ``files``: module -> (path shown, source);
    ``allowed_pairs``: (importer, imported) pairs allowed by name, inside a function only."""
    modules = set(files) | {m + ".__init__" for m, (p, _) in files.items() if p.endswith("__init__.py")}
    out = []
    graph = nx.DiGraph()
    for me, (path, src) in files.items():
        mine = layer_of(me, where)
        if mine is None:
            out.append(f"{path}: module {me} is in no layer of docs/architecture.md")
            continue
        for target, names, line, _top in imports_of(src, me, modules):
            theirs = layer_of(target, where)
            if theirs is None:
                out.append(f"{path}:{line}: imports {target}, which is in no layer")
                continue
            if theirs not in allowed[mine] and not ((me, target) in allowed_pairs and not _top):
                out.append(f"{path}:{line}: {mine} module {me} imports {target} ({theirs})")
            private = [n for n in names if n.startswith("_") and not n.startswith("__")]
            if theirs != mine and mine != "lab" and private:
                out.append(f"{path}:{line}: {me} imports private names {private} of {target} ({theirs})")
            if target != me and not me.startswith(target + "."):   # a package's own __init__ is no cycle
                graph.add_edge(me, target)
    for cycle in nx.simple_cycles(graph):
        out.append("import cycle: " + " -> ".join(cycle + cycle[:1]))
    return out


def package_sources() -> dict[str, tuple[str, str]]:
    files = [p for d in ("endocrine", "sim") for p in (ROOT / d).rglob("*.py") if "__pycache__" not in p.parts]
    return {module_name(p): (str(p.relative_to(ROOT)), p.read_text(encoding="utf-8")) for p in files}


def test_every_import_runs_down_the_layers_of_the_doc():
    text = DOC.read_text(encoding="utf-8")
    where, allowed = layer_table(text)
    assert {"base", "lang", "backend", "sim", "lab", "facade"} <= set(allowed)
    assert len(exceptions(text)) <= 1, "docs/architecture.md allows more than one wrong-way import"
    found = violations(package_sources(), where, allowed, exceptions(text))
    assert not found, "\n".join(found)


def test_the_doc_names_every_package_that_exists():
    where, _ = layer_table(DOC.read_text(encoding="utf-8"))
    for pkg in ("lang", "backend", "lab"):
        assert (ROOT / "endocrine" / pkg / "__init__.py").is_file()
        assert f"endocrine.{pkg}" in where
    assert (ROOT / "sim" / "__init__.py").is_file() and "endocrine.sim" in where
    for m in [k for k in where if k.count(".") == 1 and k.split(".")[1].startswith(("_", "outputs", "progress", "style"))]:
        assert (ROOT / "endocrine" / (m.split(".")[1] + ".py")).is_file(), f"the doc names {m}, which does not exist"


WHERE = {"endocrine.lang": "lang", "endocrine.backend": "backend", "endocrine.sim": "sim", "endocrine.lab": "lab",
         "endocrine._gc": "base", "endocrine": "facade"}
ALLOWED = {"base": {"base"}, "lang": {"base", "lang"}, "backend": {"base", "lang", "backend"},
           "sim": {"base", "lang", "backend", "sim"}, "lab": {"base", "lang", "backend", "sim", "lab", "facade"},
           "facade": {"lang", "backend", "lab"}}


@pytest.mark.parametrize("src, expected", [
    ("def f():\n    from endocrine.sim import engine\n", "lang module endocrine.lang.x imports endocrine.sim.engine"),
    ("from endocrine.lab.api import run\n", "lang module endocrine.lang.x imports endocrine.lab.api"),
    ("from ..lab import api\n", "imports endocrine.lab.api"),
    ("import endocrine.sim.runner\n", "imports endocrine.sim.runner"),
])
def test_a_wrong_way_import_is_found(src, expected):
    files = {"endocrine.lang.x": ("endocrine/lang/x.py", src), "endocrine.lang": ("endocrine/lang/__init__.py", ""),
             "endocrine.sim.engine": ("sim/engine/__init__.py", ""), "endocrine.sim.runner": ("sim/runner.py", ""),
             "endocrine.lab.api": ("endocrine/lab/api.py", ""), "endocrine.lab": ("endocrine/lab/__init__.py", "")}
    found = violations(files, WHERE, ALLOWED)
    assert any(expected in v for v in found), found


def test_private_names_and_cycles_and_unplaced_modules_are_found():
    files = {"endocrine.sim.runner": ("sim/runner.py", "from endocrine.lang.x import _mix\n"),
             "endocrine.lang.x": ("endocrine/lang/x.py", "from endocrine.lang.y import b\n"),
             "endocrine.lang.y": ("endocrine/lang/y.py", "def f():\n    from endocrine.lang.x import a\n"),
             "endocrine.stray": ("endocrine/stray.py", "")}
    found = "\n".join(violations(files, WHERE, ALLOWED))
    assert "private names ['_mix']" in found
    assert "import cycle: endocrine.lang.x -> endocrine.lang.y -> endocrine.lang.x" in found or \
           "import cycle: endocrine.lang.y -> endocrine.lang.x -> endocrine.lang.y" in found
    assert "module endocrine.stray is in no layer" in found


def test_an_allowed_exception_holds_only_inside_a_function():
    pairs = {("endocrine.lang.x", "endocrine.sim.runner")}
    files = {"endocrine.lang.x": ("endocrine/lang/x.py", "def f():\n    from endocrine.sim.runner import a\n"),
             "endocrine.sim.runner": ("sim/runner.py", "")}
    assert violations(files, WHERE, ALLOWED, pairs) == []
    files["endocrine.lang.x"] = ("endocrine/lang/x.py", "from endocrine.sim.runner import a\n")
    assert violations(files, WHERE, ALLOWED, pairs)
