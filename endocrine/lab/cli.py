"""The ``endocrine`` command line (click)."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from endocrine._version import __version__
from endocrine.backend import registry
from endocrine.outputs import OutputPath, force_option
from endocrine.lang.diagnostics import render

EXIT_OK, EXIT_ERRORS, EXIT_USAGE = 0, 1, 2


def _expand(files: tuple[str, ...]) -> list[Path]:
    out = []
    for f in files:
        p = Path(f)
        if p.is_dir():
            out += sorted(p.rglob("*.endo"))
        else:
            out.append(p)
    return out


def _check_one(path: Path, search=()):
    from endocrine.lang.frontend import check_file
    return check_file(path, str(path), search)


PATH_OPTION = click.option("--path", "search", multiple=True, type=click.Path(file_okay=False),
                           metavar="DIR", help="a folder to look up imports in, after the importing file's "
                                               "own (repeatable; also $ENDO_PATH)")


def _inputs(file, res) -> list:
    """Every file a command read: the model and each module it imports."""
    return [file] + [f for f in (res.model.files if res.model else []) if f]


def _print_diags(res, color: bool, stream=None):
    for d in res.diagnostics:
        click.echo(render(d, res.sources, color=color), file=stream or sys.stderr)


def _need_model(path: str, search=()):
    """Check a file; print its diagnostics and exit 1 if it has errors."""
    p = Path(path)
    if not p.exists():
        raise click.UsageError(f"no such file: {path}")
    res = _check_one(p, search)
    if not res.ok:
        _print_diags(res, sys.stderr.isatty())
        n = len(res.errors)
        click.echo(f"{path}: {n} error{'s' if n != 1 else ''}; nothing written", err=True)
        sys.exit(EXIT_ERRORS)
    return res


class _Group(click.Group):
    """The command group; a file-system error no command foresaw (a path longer than the
    system allows, a folder that vanished) is a one-line message naming the path, not a
    traceback. The simulator's commands are registered when one of them is asked for (or the
    list of commands), so the compiler's commands never import it (nor Numba)."""

    _simulator_loaded = False

    def _load_simulator(self):
        if not _Group._simulator_loaded:
            _Group._simulator_loaded = True
            _register_simulator()

    def get_command(self, ctx, cmd_name):
        cmd = super().get_command(ctx, cmd_name)
        if cmd is None and self is main:
            self._load_simulator()
            cmd = super().get_command(ctx, cmd_name)
        return cmd

    def list_commands(self, ctx):
        if self is main:
            self._load_simulator()
        return super().list_commands(ctx)

    def invoke(self, ctx):
        from endocrine._gc import few_collections       # (a command builds one large graph: see there)
        try:
            with few_collections():
                return super().invoke(ctx)
        except OSError as e:
            name = str(e.filename) if e.filename is not None else ""
            shown = name if len(name) <= 80 else name[:77] + "..."
            raise click.ClickException(f"{shown + ': ' if shown else ''}{e.strerror or e}") from None
        except UnicodeDecodeError as e:
            raise click.ClickException(f"a file given is not UTF-8 text ({e.reason} at byte {e.start})") from None


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="endocrine")
def main():
    """endocrine: write virtual-hormone swarm controllers in .endo files, check them,
    draw them and compile them."""


@main.command()
@click.argument("files", nargs=-1, required=True, type=click.Path())
@click.option("--format", "fmt", type=click.Choice(["text", "json"]), default="text", show_default=True,
              help="text for people, json for editors and other tools")
@click.option("--explain", is_flag=True, help="print the static analysis of every hormone as a table")
@click.option("--color/--no-color", default=None, help="colour the diagnostics (default: when a terminal)")
@PATH_OPTION
def check(files, fmt, explain, color, search):
    """Check .endo models (and folders of them): syntax, names, types, host profile, meaning.

    Exit status: 0 when there are no errors (warnings are printed), 1 when there are errors,
    2 for usage errors.
    """
    paths = _expand(files)
    if not paths:
        raise click.UsageError(f"no .endo files found in {', '.join(map(str, files))}")
    color = sys.stderr.isatty() if color is None else color
    results, any_err = [], False
    for p in paths:
        if not p.exists():
            raise click.UsageError(f"no such file: {p}")
        res = _check_one(p, search)
        results.append(res)
        any_err |= not res.ok
        if fmt == "text":
            _print_diags(res, color)
            if explain and res.model is not None and res.analysis is not None:
                from endocrine.lang.explain import explain_table
                click.echo(explain_table(res))
    if fmt == "json":
        out = [{"file": r.path, "ok": r.ok, "diagnostics": [d.to_json() for d in r.diagnostics]}
               for r in results]
        if explain:
            from endocrine.lang.explain import explain_json
            for o, r in zip(out, results):
                if r.model is not None:
                    o["analysis"] = explain_json(r)
        click.echo(json.dumps(out, indent=2))
    else:
        errs = sum(len(r.errors) for r in results)
        warns = sum(len(r.diagnostics) - len(r.errors) for r in results)
        click.echo(f"checked {len(results)} file{'s' if len(results) != 1 else ''}: "
                   f"{errs} error{'s' if errs != 1 else ''}, {warns} warning{'s' if warns != 1 else ''}",
                   err=True)
    sys.exit(EXIT_ERRORS if any_err else EXIT_OK)


@main.command()
@click.argument("file", type=click.Path())
@click.option("--format", "fmt", type=click.Choice(["dot", "json", "svg", "png"]), default=None,
              help="default: from the extension of -o, else dot")
@click.option("-o", "--output", type=OutputPath(), default=None, help="where to write (default: stdout for dot/json)")
@click.option("--params", is_flag=True, help="also draw the parameters")
@click.option("--title", default=None, help="svg/png: the picture's title (default: the model's name and doc)")
@click.option("--style", default=None, metavar="NAME|FILE", help="svg/png: a matplotlib style or .mplstyle file")
@PATH_OPTION
@force_option
def graph(file, fmt, output, params, title, style, search, force=False):
    """Draw the hormone network: inputs, derived values, hormones, memories, states, outputs.

    Stimulus edges are green, inhibitor edges red with a bar, previous-tick edges dashed;
    transitions carry their guards, the initial state has a double ring, and each state has
    the colour it has in every trace plot and render (docs/figures.md).
    """
    from endocrine.style import StyleError, check_style
    try:
        check_style(style)
    except StyleError as e:
        raise click.UsageError(str(e))
    if fmt is None:
        fmt = Path(output).suffix.lstrip(".").lower() if output is not None else "dot"
        if fmt not in ("dot", "json", "svg", "png"):
            raise click.UsageError(f"cannot tell the format from '{output}'; give --format dot|json|svg|png")
    if fmt in ("svg", "png") and output is None:
        raise click.UsageError(f"--format {fmt} needs -o FILE")
    from endocrine.outputs import atomic_output, atomic_write, check_output
    if output is not None:
        check_output(output, [file], "-o", force=force)
    res = _need_model(file, search)
    from endocrine.lang.drawing import draw, to_dot
    from endocrine.lang.graph import to_json
    if fmt == "dot":
        text = to_dot(res.graph, params, model=res.model, sources=res.sources)
    elif fmt == "json":
        text = json.dumps(to_json(res.graph), indent=2)
    else:
        with atomic_output(output, _inputs(file, res), "-o", force) as tmp:
            draw(res.graph, tmp, fmt, params, model=res.model, sources=res.sources, style=style,
                 title=title if title is not None else f"{res.model.name}: {res.model.doc or ''}".strip(": "))
        click.echo(f"wrote {output}", err=True)
        return
    if output is not None:
        atomic_write(output, text, _inputs(file, res), "-o", force)
        click.echo(f"wrote {output}", err=True)
    else:
        click.echo(text, nl=False)


@main.command()
@click.argument("file", type=click.Path())
@click.option("--target", type=click.Choice(["ir"] + registry.with_source()), default="ir",
              show_default=True,
              help="ir: the validated IR as JSON; " + "; ".join(f"{n}: {registry.get(n).description}"
                                                           for n in registry.with_source()))
@click.option("-o", "--output", type=OutputPath(), default=None,
              help="a file (default stdout), or a directory for a target that writes a module (numba, argos)")
@click.option("--checked", is_flag=True, help="numba: the variant that traps NaN and infinities")
@click.option("--report", is_flag=True, help="print the resources: bytes of state per robot and per message, "
                                             "operations per tick")
@click.option("--family", "families", multiple=True, metavar="NAME=K",
              help="--report: size of a family the host defines (default 3)")
@PATH_OPTION
@force_option
def compile(file, target, output, checked, report, families, search, force=False):
    """Compile a model to a target."""
    from endocrine.outputs import OutputError, atomic_write, check_output
    if output is not None:
        check_output(output, [file], "-o", folder=target != "ir" and registry.get(target).output == "dir",
                     force=force)
    res = _need_model(file, search)
    if report:
        from endocrine.backend.c_build import format_report, resource_report
        try:
            rep = resource_report(res.model, _family_sizes(families))
        except ValueError as e:
            raise click.UsageError(str(e)) from None
        click.echo(format_report(rep), err=bool(output) or target != "ir")
    t = registry.get(target) if target != "ir" else None
    if t is not None and t.write is not None:      # a target that writes a folder of sources (argos)
        if not output:
            raise click.UsageError(f"--target {target} writes a directory: give -o DIR")
        out = Path(output)
        if out.exists() and not out.is_dir():
            raise click.UsageError(f"--target {target} writes into a directory; '{output}' is a file")
        try:
            written = t.write(res.model, out)
        except ValueError as e:              # the target refuses the model (ArgosTargetError)
            raise click.ClickException(str(e))
        for w in written:
            click.echo(f"wrote {w}", err=True)
        return
    if target == "ir":
        if report and not output:
            return
        text = res.model.model_dump_json(indent=2) + "\n"
    else:
        text = t.source(res.model, checked=checked)
        if t.output == "dir" and output:
            out = Path(output)
            if out.exists() and not out.is_dir():
                raise click.UsageError(f"--target {target} writes into a directory; '{output}' is a file")
            try:
                out.mkdir(parents=True, exist_ok=True)
            except OSError as e:
                raise OutputError(f"-o: cannot create the folder '{output}': {e.strerror or e}") from None
            output = out / f"{res.model.name}{t.suffix}"
    if output:
        atomic_write(output, text, _inputs(file, res), "-o", force)
        click.echo(f"wrote {output}", err=True)
    else:
        click.echo(text, nl=False)


def _family_sizes(families) -> dict:
    sizes = {}
    for f in families:
        name, _, k = f.partition("=")
        if not k.isdigit() or int(k) < 1:
            raise click.UsageError(f"--family wants NAME=K with K >= 1, got '{f}'")
        sizes[name] = int(k)
    return sizes


@main.command()
@click.argument("file", type=click.Path())
@click.option("--target", type=click.Choice(registry.runnable()), default="numba", show_default=True,
              help="; ".join(f"{n}: {registry.get(n).description}" for n in registry.runnable()))
@click.option("--robots", type=click.IntRange(1, 100_000), default=16, show_default=True)
@click.option("--ticks", type=click.IntRange(1, 10_000_000), default=300, show_default=True)
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True)
@click.option("--family", "families", multiple=True, metavar="NAME=K",
              help="size of a family the host defines (default 3)")
@PATH_OPTION
def verify(file, target, robots, ticks, seed, families, search):
    """Drive a target and the reference interpreter with the same random admissible inputs and
    print the largest difference per hormone, memory and output. Exit 1 above 1e-12."""
    res = _need_model(file, search)
    sizes = _family_sizes(families)
    from endocrine.backend.verify import verify as run_verify
    from endocrine.backend.c_build import NoCompiler
    t = registry.get(target)
    why = t.missing() if t.missing else None
    if why:
        click.echo(f"error: target '{target}' is not available: {why}", err=True)
        sys.exit(EXIT_USAGE)
    try:
        rep = run_verify(res.model, target, robots, ticks, seed, families=sizes)
    except NoCompiler as e:
        click.echo(f"error: {e}", err=True)
        sys.exit(EXIT_USAGE)
    except (ValueError, ZeroDivisionError, RuntimeError) as e:
        click.echo(f"error: {e}", err=True)
        sys.exit(EXIT_ERRORS)
    click.echo(rep.table())
    sys.exit(EXIT_OK if rep.ok else EXIT_ERRORS)


@main.command()
@click.option("-o", "--output", type=OutputPath(), default=None)
@force_option
def schema(output, force=False):
    """Print the JSON schema of the IR that `compile --target ir` writes."""
    from endocrine.lang.ir import json_schema
    text = json.dumps(json_schema(), indent=2)
    if output is not None:
        from endocrine.outputs import atomic_write
        atomic_write(output, text + "\n", (), "-o", force)
    else:
        click.echo(text)


@main.command()
def profiles():
    """List the host profiles and what each provides."""
    from endocrine.lang.profiles import available_profiles, load_profile
    for name in available_profiles():
        p = load_profile(name)
        click.echo(f"{name}: {p.doc}")
        for title, values in (("inputs", p.inputs), ("outputs", p.outputs)):
            click.echo(f"  {title}:" + ("" if values else " -"))
            width = max((len(k) for k in values), default=0)
            specs = {k: _value_spec(v) for k, v in values.items()}
            sw = max((len(t) for t in specs.values()), default=0)
            for k, v in values.items():       # with what each means (the profile's doc)
                click.echo(f"    {k:<{width}}  {specs[k]:<{sw}}  {v.doc}".rstrip())
        click.echo(f"  behaviours: {', '.join(p.behaviours)}")
        if p.families:
            click.echo(f"  families:   {', '.join(p.families)}")
        click.echo(f"  messages:   {'yes' if p.messages else 'no'}")


def _value_spec(v) -> str:
    """``float in 0..60 cm/s``: the type, range and unit of a host value."""
    text = v.type
    if v.range is not None:
        text += f" in {v.range[0]:g}..{v.range[1]:g}"
    if v.unit:
        text += f" {v.unit}"
    return text


@main.command("fmt")
@click.argument("files", nargs=-1, required=True, type=click.Path())
@click.option("--check", "check_only", is_flag=True,
              help="write nothing; exit 1 if a file is not formatted (for CI)")
@click.option("--write", "-w", is_flag=True, help="rewrite the files in place (default: print to stdout)")
def fmt_command(files, check_only, write):
    """Format .endo models (and folders of them): indentation, spacing, blank lines.

    Comments and column alignment are kept; a file with syntax errors is refused (its
    diagnostics are printed). Exit status: 0 formatted (or, with --check, already formatted),
    1 not formatted or refused, 2 usage errors.
    """
    from endocrine.lang.fmt import FormatError, format_text
    from endocrine.lang.source import read_source
    paths = _expand(files)
    if not paths:
        raise click.UsageError(f"no .endo files found in {', '.join(map(str, files))}")
    if len(paths) > 1 and not (check_only or write):
        raise click.UsageError("several files: give --write or --check")
    bad = 0
    for p in paths:
        if not p.exists():
            raise click.UsageError(f"no such file: {p}")
        src, diags = read_source(p, str(p))
        if src is None:
            for d in diags:
                click.echo(render(d, None, color=sys.stderr.isatty()), file=sys.stderr)
            bad += 1
            continue
        try:
            out = format_text(src.text, str(p))
        except FormatError as e:
            for d in e.diagnostics:
                click.echo(render(d, {str(p): src.text}, color=sys.stderr.isatty()), file=sys.stderr)
            click.echo(str(e), err=True)
            bad += 1
            continue
        if check_only:
            if out != src.text:
                click.echo(f"{p}: not formatted (run: endocrine fmt --write {p})", err=True)
                bad += 1
        elif write:
            if out != src.text:
                p.write_text(out, encoding="utf-8")
                click.echo(f"formatted {p}", err=True)
        else:
            click.echo(out, nl=False)
    sys.exit(EXIT_ERRORS if bad else EXIT_OK)


@main.command()
def lsp():
    """Run the language server on stdin/stdout (for editors: diagnostics, hover, go to
    definition, references, completion, rename, symbols, formatting).

    Needs the 'lsp' extra: pip install "endocrine[lsp]".
    """
    try:
        from endocrine.lang.lsp import serve
    except ImportError as e:
        click.echo(f"the language server needs pygls: pip install \"endocrine[lsp]\" ({e})", err=True)
        sys.exit(EXIT_USAGE)
    serve()


@main.command()
@click.argument("model", type=click.Path())
@click.option("--scenario", "scenario", required=True, help="a scenario name (e.g. ch4/octagon) or a TOML file")
@click.option("--robots", type=click.IntRange(1, 100_000), default=None,
              help="swarm size (default: the scenario's), in the scenario's arena, as for `run`")
@click.option("--scale-arena", is_flag=True,
              help="with --robots: scale the arena and items to keep the scenario's density")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--param", "params", multiple=True, metavar="NAME=VALUE", help="override a model parameter")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
              help="change a scenario key, dotted (robots.count=20; repeatable), as for `run`")
@click.option("--ticks", type=click.IntRange(1, 10_000_000), default=None, help="default: the scenario's")
@click.option("--port", type=click.IntRange(0, 65535), default=8765, show_default=True,
              help="port on 127.0.0.1 (0: any free one)")
@click.option("--no-browser", is_flag=True, help="do not open a browser; print the address")
@click.option("--paused", is_flag=True, help="the page opens paused at tick 0 (default: it plays)")
def view(model, scenario, robots, scale_arena, seed, params, ticks, port, no_browser, paused, sets=()):
    """Watch MODEL run in SCENARIO in the browser: the arena, the robots coloured by state,
    play/pause/step/speed, click a robot to plot its hormones, the state machine.

    Serves on the loopback address only (http://127.0.0.1:PORT/); each page gets its own
    replicate. Needs the 'view' extra: pip install "endocrine[view]".
    """
    try:
        import aiohttp  # noqa: F401
        from endocrine.sim.runner import ScenarioMismatch, Simulation
        from endocrine.sim.scenario import ScenarioError, load, scaled
    except ImportError as e:
        click.echo(f"the viewer needs aiohttp and the simulator: pip install \"endocrine[view]\" ({e})", err=True)
        sys.exit(EXIT_USAGE)
    from endocrine import compile_model
    from endocrine.lang.frontend import check_file
    from endocrine.lab.viewer import Stepper, serve
    overrides = {}
    for p in params:
        name, eq, value = p.partition("=")
        if not eq or not name:
            raise click.UsageError(f"--param wants NAME=VALUE, got '{p}'")
        v = value.strip().lower()
        try:
            overrides[name] = 1.0 if v == "true" else 0.0 if v == "false" else float(value)
        except ValueError:
            raise click.UsageError(f"--param wants NAME=VALUE with a number, got '{p}'") from None
    if not Path(model).exists():
        raise click.UsageError(f"no such model file: {model}")
    from endocrine.lab.sim_commands import parse_sets
    from endocrine.lab.experiment import scenario_with
    scenario_sets = parse_sets(sets)
    try:
        sc = load(scenario)
    except ScenarioError as e:
        raise click.ClickException(str(e))
    try:
        sc = scenario_with(sc.name, scenario_sets, base=sc)       # validated by the scenario's schema
    except ScenarioError as e:
        raise click.ClickException(f"--set: {e}")
    if scale_arena and not robots:
        raise click.UsageError("--scale-arena scales the scenario to --robots N; give --robots")
    if scale_arena and robots != sc.robots.count:
        sc, robots = scaled(sc, robots), None        # the scaled scenario has N robots
    res = check_file(model)
    if not res.ok:
        _print_diags(res, sys.stderr.isatty())
        raise click.ClickException(f"{model} has errors; nothing to show")
    try:
        # checked, as `run` and `experiment` compile it: the same cached kernel, and a value
        # becoming NaN stops the replicate with its .endo line
        ctl = compile_model(res.model, params=overrides, checked=True)
        Simulation(ctl, sc, robots=robots, ticks=ticks)          # the scenario can serve the model
    except (ScenarioMismatch, ValueError) as e:
        raise click.ClickException(str(e))
    try:
        Stepper(Simulation(ctl, sc, robots=robots, ticks=ticks), seed).step(1)      # load before serving
    except (RuntimeError, ValueError) as e:
        raise click.ClickException(str(e))

    def announce(url):
        click.echo(f"endocrine view: {res.model.name} in {sc.name} at {url}  (Ctrl-C stops)", err=True)
        click.echo(url)
        sys.stdout.flush()
    try:
        serve(lambda: Simulation(ctl, sc, robots=robots, ticks=ticks), port=port, seed=seed,
              open_browser=not no_browser, announce=announce, autoplay=not paused)
    except OSError as e:
        raise click.ClickException(f"cannot serve on 127.0.0.1:{port}: {e.strerror or e}")


def _register_simulator():
    try:
        from endocrine.lab.sim_commands import register
    except ImportError:   # the simulator is optional for the compiler
        return
    register(main)


if __name__ == "__main__":
    main()
