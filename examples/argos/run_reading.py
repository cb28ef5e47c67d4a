#!/usr/bin/env python3
"""Run an ARGoS experiment of examples/argos under a *reading*: model parameters overridden,
for N seeds, headless.

    python examples/argos/run_reading.py EXPERIMENT.argos [--model MODEL.endo]
        [--param NAME=VALUE ...] [--reading READINGS.toml:NAME] [--attr TAG.ATTR=VALUE ...]
        [-n SEEDS] [-s FIRST_SEED] [-o OUTDIR] [--dry-run]

How the parameters reach the robots: the model is compiled with ``endocrine compile MODEL
--target argos`` into a plugin of its own (examples/argos/build/reading-<model>-<hash>/); the
generated controller starts from the model's defaults (``<model>_default_params`` in the C
header) and then reads *every* parameter the model declares from the ``<params><model .../>``
node of its controller in the ``.argos`` file. This script writes the overridden values there
(each run gets its own copy of the experiment file), so one plugin serves every reading.
A parameter the model does not declare is an error (the controller would ignore it silently);
one whose default depends on an overridden parameter is written too, with its new value.

- ``--param NAME=VALUE``: a model parameter (``true``/``false`` for a switch).
- ``--reading FILE:NAME``: the ``params`` of reading NAME of a readings file
  (``models/chN/readings.toml``: ``[[reading]]`` tables with ``name``, ``params``, ``set``);
  parameters the model does not declare are skipped (as the readings format says), and the
  scenario keys of its ``set`` that have an ARGoS counterpart in these experiment files
  (``SCENARIO_KEYS`` below) are applied; any other is an error. ``--param`` wins over it.
- ``--attr TAG.ATTR=VALUE``: set attribute ATTR on every element TAG of the experiment file,
  e.g. ``--attr behaviour.avoid_range=0.5``, ``--attr foraging.respawn=true``,
  ``--attr entity.quantity=5``.

The experiment's endocrine controllers (``endocrine_sleep_controller`` runs
models/ch4/sleep.endo, ``endocrine_hibas_controller`` models/ch5/hibas.endo, unless ``--model``
says otherwise) are switched to the generated controller; the area family's size is the number
of ``areaK_rect`` areas of the loop functions; ``rab_data_size`` is set to the model's message.
Writes OUTDIR (default examples/argos/results/<experiment>-<reading>) with summary.csv,
timeseries_<seed>.csv, positions_<seed>.csv, log_<seed>.txt, run_<seed>.argos and
reading.json (the model, the values written, the seeds, each run's wall time). ARGoS is found on
PATH or under $ARGOS_PREFIX (or --argos-prefix).
"""
from __future__ import annotations

import argparse
import csv
import hashlib
import json
import os
import shutil
import statistics
import subprocess
import sys
import time
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent

# the hand-written controllers' tags and the models they run
DEFAULT_MODELS = {
    "endocrine_sleep_controller": "models/ch4/sleep.endo",
    "endocrine_hibas_controller": "models/ch5/hibas.endo",
}
# scenario keys (readings.toml `set`) -> (element, attribute) of these experiment files
SCENARIO_KEYS = {
    "sensors.avoid_range": ("behaviour", "avoid_range"),
    "sensors.camera": ("foraging", "camera_range"),
    "items.respawn": ("foraging", "respawn"),
    "ticks": ("experiment", "length"),      # converted: ticks of 0.1 s -> seconds
}


class ReadingError(Exception):
    """Bad input: the message says where and what to do."""


def fail(msg: str, code: int = 2):
    print(f"run_reading.py: {msg}", file=sys.stderr)
    sys.exit(code)


def parse_value(text: str, where: str) -> float:
    v = text.strip().lower()
    if v in ("true", "false"):
        return 1.0 if v == "true" else 0.0
    try:
        return float(text)
    except ValueError:
        raise ReadingError(f"{where}: '{text}' is not a number (or true/false)") from None


def parse_pairs(pairs, what: str) -> dict:
    out = {}
    for p in pairs or ():
        name, eq, value = p.partition("=")
        if not eq or not name.strip():
            raise ReadingError(f"{what} wants NAME=VALUE, got '{p}'")
        out[name.strip()] = value.strip()
    return out


def load_reading(spec: str) -> tuple[dict, dict, str]:
    """``FILE:NAME`` -> (params, set, name) of that reading."""
    file, sep, name = spec.rpartition(":")
    if not sep or not file or not name:
        raise ReadingError(f"--reading wants FILE:NAME (e.g. models/ch4/readings.toml:default), got '{spec}'")
    path = Path(file)
    if not path.is_file():
        raise ReadingError(f"--reading: no such readings file {file}")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as e:
        raise ReadingError(f"{file}: {e}") from None
    readings = data.get("reading", [])
    if not isinstance(readings, list):
        raise ReadingError(f"{file}: 'reading' must be an array of tables ([[reading]])")
    names = [r.get("name", "?") for r in readings]
    for k, r in enumerate(readings):
        if r.get("name") == name:
            params, set_ = r.get("params", {}), r.get("set", {})
            if not isinstance(params, dict) or not isinstance(set_, dict):
                raise ReadingError(f"{file}: reading '{name}' (table {k + 1}): 'params' and 'set' must be tables")
            return params, set_, name
    raise ReadingError(f"{file}: no reading named '{name}'; it has {', '.join(names) or 'none'}")


def load_model(path: str):
    from endocrine.lang.frontend import check_file
    if not Path(path).is_file():
        raise ReadingError(f"no such model file {path}")
    res = check_file(path)
    if not res.ok:
        msgs = "; ".join(str(d) for d in res.diagnostics[:5]) if hasattr(res, "diagnostics") else ""
        raise ReadingError(f"{path} has errors (endocrine check {path}){': ' + msgs if msgs else ''}")
    return res.model


def resolve_params(m, overrides: dict, where: str) -> dict:
    """The parameter values that differ from the model's defaults under ``overrides``
    (dependent defaults included), as the C controller reads them."""
    import endocrine
    base = endocrine.compile_model(m, target="reference").params
    try:
        new = endocrine.compile_model(m, params=overrides, target="reference").params
    except ValueError as e:
        raise ReadingError(f"{where}: {e}") from None
    return {k: v for k, v in new.items() if k not in base or v != base[k] or k in overrides}


def area_family(m):
    fams = [f for f in m.families if any(i.type == f"index:{f.name}" for i in m.inputs)]
    return fams[0] if fams else None


def message_size(m, sizes: dict) -> int:
    return 8 * sum(sizes.get(em.family, 1) if em.family else 1 for em in m.emits)


def build_plugin(m, model_path: str, defines: dict, env: dict, jobs: int) -> tuple[Path, str]:
    """Generate the model's ARGoS plugin (only rewriting files that changed) and build it.
    Returns (library path without extension, controller tag)."""
    from endocrine.backend.c import cname
    from endocrine.backend.argos import write_argos
    import tempfile
    text = Path(model_path).read_bytes()
    key = hashlib.sha256(text + json.dumps(defines, sort_keys=True).encode()).hexdigest()[:10]
    d = HERE / "build" / f"reading-{m.name}-{key}"
    src = d / "src"
    with tempfile.TemporaryDirectory() as tmp:
        written = write_argos(m, Path(tmp))
        src.mkdir(parents=True, exist_ok=True)
        for f in written:
            dst = src / f.name
            if not dst.exists() or dst.read_bytes() != f.read_bytes():
                shutil.copyfile(f, dst)
    flags = " ".join(f"-D{k}={v}" for k, v in sorted(defines.items()))
    b = d / "build"
    log = d / "build.log"
    with open(log, "w") as fh:
        cfg = ["cmake", "-S", str(src), "-B", str(b), "-DCMAKE_BUILD_TYPE=Release", f"-DCMAKE_CXX_FLAGS={flags}"]
        r = subprocess.run(cfg, stdout=fh, stderr=subprocess.STDOUT, env=env)
        if r.returncode == 0:
            r = subprocess.run(["cmake", "--build", str(b), "-j", str(jobs)], stdout=fh, stderr=subprocess.STDOUT, env=env)
    if r.returncode != 0:
        tail = log.read_text(errors="replace").splitlines()[-25:]
        raise ReadingError("building the generated plugin failed (log " + str(log) + "):\n" + "\n".join(tail))
    return b / f"libendocrine_{cname(m.name)}", f"endocrine_{cname(m.name)}_controller"


def fmt(v: float) -> str:
    return repr(float(v)) if float(v) != int(v) else str(int(v))


def rewrite(tree: ET.ElementTree, *, seed: int, label: str, out: Path, lib: Path, tags: dict, values: dict,
            rab_size: int | None, attrs: list) -> ET.ElementTree:
    """A copy of the experiment for one run (the tree is changed in place; pass a fresh one)."""
    root = tree.getroot()
    exp = root.find("framework/experiment")
    if exp is None:
        raise ReadingError("the experiment file has no <framework><experiment>")
    exp.set("random_seed", str(seed))
    ctrls = root.find("controllers")
    for c in list(ctrls):
        if c.tag not in tags:
            continue
        c.tag = tags[c.tag]
        c.set("library", str(lib))
        params = c.find("params")
        if params is None:
            params = ET.SubElement(c, "params")
        node = params.find("model")
        if node is None:
            node = ET.SubElement(params, "model")
        for k, v in values.items():
            node.set(k, fmt(v))
    lf = root.find("loop_functions")
    if lf is not None and "libendocrine" in lf.get("library", ""):
        lf.set("library", str(lib))
    for fo in root.iter("foraging"):
        fo.set("label", label)
        fo.set("summary", str(out / "summary.csv"))
        fo.set("timeseries", str(out / f"timeseries_{seed}.csv"))
        fo.set("positions", str(out / f"positions_{seed}.csv"))
    if rab_size is not None:
        for fb in root.iter("foot-bot"):
            fb.set("rab_data_size", str(rab_size))
    for tag, attr, value in attrs:
        els = list(root.iter(tag))
        if not els:
            raise ReadingError(f"--attr {tag}.{attr}: the experiment file has no <{tag}> element")
        for e in els:
            e.set(attr, value)
    return tree


def parse_xml(path: Path) -> ET.ElementTree:
    try:
        return ET.parse(path, parser=ET.XMLParser(target=ET.TreeBuilder(insert_comments=True)))
    except ET.ParseError as e:
        raise ReadingError(f"{path}: {e}") from None


def argos_env(prefix: str | None) -> dict:
    env = dict(os.environ)
    if prefix:
        p = Path(prefix)
        env["PATH"] = f"{p / 'bin'}:{env.get('PATH', '')}"
        env["LD_LIBRARY_PATH"] = f"{p / 'lib/argos3'}" + (f":{env['LD_LIBRARY_PATH']}" if env.get("LD_LIBRARY_PATH") else "")
        env["ARGOS_PLUGIN_PATH"] = str(p / "lib/argos3")
        env["CMAKE_PREFIX_PATH"] = f"{p / 'share/argos3/cmake'}:{p}" + (
            f":{env['CMAKE_PREFIX_PATH']}" if env.get("CMAKE_PREFIX_PATH") else "")
    return env


def summarise(path: Path) -> list[str]:
    rows = list(csv.DictReader(open(path)))
    lines = [f"{len(rows)} runs, {path}"]
    for k in rows[0]:
        if k in ("label", "seed"):
            continue
        v = [float(r[k]) for r in rows]
        sd = statistics.stdev(v) if len(v) > 1 else 0.0
        lines.append(f"  {k:28s} mean {statistics.mean(v):12.4f}  sd {sd:10.4f}  min {min(v):10.4f}  max {max(v):10.4f}")
    return lines


def plan(args) -> dict:
    """Everything but the building and running: checks the input, returns what to do."""
    exp = Path(args.experiment)
    if not exp.is_file():
        raise ReadingError(f"no such experiment file {args.experiment}")
    tree = parse_xml(exp)
    root = tree.getroot()
    ctrls = root.find("controllers")
    if ctrls is None:
        raise ReadingError(f"{exp}: no <controllers>")
    ours = [c for c in ctrls if isinstance(c.tag, str) and c.tag.startswith("endocrine_") and c.tag.endswith("_controller")]
    if not ours:
        raise ReadingError(f"{exp}: no endocrine controller (a <endocrine_..._controller> element) to run")
    model_paths = {args.model} if args.model else {DEFAULT_MODELS.get(c.tag) for c in ours}
    if None in model_paths:
        unknown = [c.tag for c in ours if c.tag not in DEFAULT_MODELS]
        raise ReadingError(f"{exp}: controller <{unknown[0]}> runs no model this script knows: give --model MODEL.endo")
    if len(model_paths) > 1:
        raise ReadingError(f"{exp}: its controllers run different models ({', '.join(sorted(model_paths))}); "
                           "give --model to run one")
    model_path = model_paths.pop()
    if not Path(model_path).is_absolute() and not Path(model_path).exists():
        model_path = str(REPO / model_path)
    m = load_model(model_path)
    declared = {q.name for q in m.params}
    overrides, skipped, attrs, reading = {}, [], [], "default"
    if args.reading:
        rparams, rset, reading = load_reading(args.reading)
        for k, v in rparams.items():
            if k in declared:
                try:
                    overrides[k] = float(v)
                except (TypeError, ValueError):
                    raise ReadingError(f"{args.reading}: params.{k} = {v!r} is not a number (or true/false)") from None
            else:
                skipped.append(k)
        for k, v in rset.items():
            if k not in SCENARIO_KEYS:
                raise ReadingError(f"{args.reading}: scenario key '{k}' has no counterpart in the ARGoS experiment "
                                   f"files this script knows ({', '.join(SCENARIO_KEYS)}); set it with --attr TAG.ATTR=VALUE")
            tag, attr = SCENARIO_KEYS[k]
            value = v
            if k == "ticks":
                value = float(v) / 10.0
            attrs.append((tag, attr, str(value).lower() if isinstance(value, bool) else fmt(value)))
    for k, v in parse_pairs(args.param, "--param").items():
        overrides[k] = parse_value(v, f"--param {k}")
    for k, v in parse_pairs(args.attr, "--attr").items():
        tag, dot, attr = k.partition(".")
        if not dot or not tag or not attr:
            raise ReadingError(f"--attr wants TAG.ATTR=VALUE (e.g. behaviour.avoid_range=0.5), got '{k}={v}'")
        attrs.append((tag, attr, v))
    values = resolve_params(m, overrides, "--param" if args.param else (args.reading or "--param"))
    fam = area_family(m)
    defines, sizes = {}, {}
    if fam is not None:
        fo = root.find(".//foraging")
        k = 0
        while fo is not None and fo.get(f"area{k}_rect"):
            k += 1
        if k == 0:
            raise ReadingError(f"{exp}: model {m.name} has the family '{fam.name}' of areas, but the loop functions "
                               "(<foraging>) define no area0_rect")
        from endocrine.backend.c import cname
        defines[f"{cname(m.name).upper()}_{cname(fam.name).upper()}_SIZE"] = k
        sizes[fam.name] = k
    name = args.name or (reading if not args.param else
                         (reading + "+" if args.reading else "") + "+".join(f"{k}={v}" for k, v in
                                                                            parse_pairs(args.param, "--param").items()))
    return dict(experiment=exp, tree_text=exp.read_text(encoding="utf-8"), model=m, model_path=model_path,
                tags={c.tag for c in ours}, values=values, overrides=overrides, skipped=skipped, attrs=attrs,
                defines=defines, rab_size=message_size(m, sizes) if m.emits else None, name=name)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("experiment", help="an .argos file of examples/argos (e.g. examples/argos/sleep_octagon.argos)")
    ap.add_argument("--model", help="the .endo model its endocrine controllers run (default: by controller tag)")
    ap.add_argument("--param", "-p", action="append", metavar="NAME=VALUE", help="override a model parameter")
    ap.add_argument("--reading", metavar="FILE:NAME", help="the params (and known set keys) of a reading")
    ap.add_argument("--attr", action="append", metavar="TAG.ATTR=VALUE", help="set an attribute in the experiment file")
    ap.add_argument("-n", "--seeds", type=int, default=10, help="number of seeds (default 10)")
    ap.add_argument("-s", "--first-seed", type=int, default=1, help="first seed (default 1)")
    ap.add_argument("-o", "--out", help="output folder (default examples/argos/results/<experiment>-<reading>)")
    ap.add_argument("--name", help="the reading's name in the output folder and reading.json")
    ap.add_argument("--argos-prefix", default=os.environ.get("ARGOS_PREFIX"), help="ARGoS install prefix ($ARGOS_PREFIX)")
    ap.add_argument("--jobs", type=int, default=int(os.environ.get("JOBS", "2")), help="build jobs (default 2)")
    ap.add_argument("--dry-run", action="store_true", help="check the input and write the first run's .argos file only")
    args = ap.parse_args(argv)
    if args.seeds < 1:
        fail("-n wants at least 1 seed")
    try:
        p = plan(args)
    except ReadingError as e:
        fail(str(e))
    exp_name = p["experiment"].stem
    safe = "".join(ch if ch.isalnum() or ch in "._+=-" else "_" for ch in p["name"])
    out = Path(args.out or HERE / "results" / f"{exp_name}-{safe}").resolve()
    out.mkdir(parents=True, exist_ok=True)
    env = argos_env(args.argos_prefix)
    print(f"model {p['model_path']} ({p['model'].name}); reading '{p['name']}'; written to <model>: "
          + (", ".join(f"{k}={fmt(v)}" for k, v in p["values"].items()) or "nothing (the defaults)"))
    if p["skipped"]:
        print(f"  (the model declares none of: {', '.join(p['skipped'])}; skipped)")
    if p["attrs"]:
        print("  experiment attributes: " + ", ".join(f"{t}.{a}={v}" for t, a, v in p["attrs"]))
    if args.dry_run:
        lib, tag = Path("build/libendocrine_" + p["model"].name), "endocrine_" + p["model"].name + "_controller"
    else:
        if shutil.which("argos3", path=env["PATH"]) is None:
            fail("argos3 not found: put it on PATH or give --argos-prefix / ARGOS_PREFIX "
                 "(examples/argos/build_argos.sh builds it)")
        try:
            lib, tag = build_plugin(p["model"], p["model_path"], p["defines"], env, args.jobs)
        except ReadingError as e:
            fail(str(e), 1)
    tags = {t: tag for t in p["tags"]}
    summary = out / "summary.csv"
    if summary.exists() and not args.dry_run:
        summary.unlink()
    runs = []
    for seed in range(args.first_seed, args.first_seed + args.seeds):
        tree = ET.ElementTree(ET.fromstring(p["tree_text"], parser=ET.XMLParser(target=ET.TreeBuilder(insert_comments=True))))
        try:
            rewrite(tree, seed=seed, label=f"{exp_name}_{seed}", out=out, lib=lib, tags=tags, values=p["values"],
                    rab_size=p["rab_size"], attrs=p["attrs"])
        except ReadingError as e:
            fail(f"{p['experiment']}: {e}")
        cfg = out / f"run_{seed}.argos"
        tree.write(cfg, encoding="unicode", xml_declaration=True)
        if args.dry_run:
            print(f"wrote {cfg} (dry run: nothing built or run)")
            return 0
        t0 = time.perf_counter()
        with open(out / f"log_{seed}.txt", "w") as log:
            r = subprocess.run(["argos3", "-n", "-c", str(cfg)], cwd=out, stdout=log, stderr=subprocess.STDOUT, env=env)
        wall = time.perf_counter() - t0
        text = (out / f"log_{seed}.txt").read_text(errors="replace")
        if r.returncode != 0:
            print("\n".join(text.splitlines()[-20:]), file=sys.stderr)
            fail(f"seed {seed} failed (exit {r.returncode}; log {out / f'log_{seed}.txt'})", 1)
        last = [ln for ln in text.splitlines() if "endocrine_foraging:" in ln]
        print(f"seed {seed}: {wall * 1000:.0f} ms wall, {last[-1].strip() if last else ''}")
        runs.append({"seed": seed, "wall_s": round(wall, 3)})
    lines = summarise(summary)
    print("\n".join(lines))
    (out / "reading.json").write_text(json.dumps({
        "experiment": str(p["experiment"]), "model": p["model_path"], "reading": p["name"],
        "reading_file": args.reading, "params_written": p["values"], "skipped_params": p["skipped"],
        "attrs": [f"{t}.{a}={v}" for t, a, v in p["attrs"]], "defines": p["defines"], "plugin": str(lib),
        "controller_tag": tag, "runs": runs}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
