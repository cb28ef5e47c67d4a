"""The ARGoS example (examples/argos): the controllers and loop functions compile with the
generated headers, against a stub of the ARGoS API (and against ARGoS itself where it is
installed), and the experiment files agree with the models and the scenarios."""
import os
import re
import shutil
import subprocess
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

import endocrine
from endocrine.backend.c import generate_c
from conftest import ROOT, run_cli

ARGOS = ROOT / "examples/argos"
SOURCES = ["endocrine_footbot.cpp", "endocrine_loop_functions.cpp", "sleep_controller.cpp", "hibas_controller.cpp"]
CXX = os.environ.get("CXX") or shutil.which("g++")
needs_cxx = pytest.mark.skipif(CXX is None, reason="no C++ compiler (g++ or $CXX) on this machine")
CXXFLAGS = ["-std=c++11", "-Wall", "-Wextra", "-Werror", "-DHIBAS_AREA_SIZE=2"]


def argos_prefix():
    """An ARGoS install with its headers: $ARGOS_PREFIX, else where argos3 is on PATH."""
    cands = []
    if os.environ.get("ARGOS_PREFIX"):
        cands.append(Path(os.environ["ARGOS_PREFIX"]))
    exe = shutil.which("argos3")
    if exe:
        cands.append(Path(exe).resolve().parent.parent)
    for p in cands:
        if (p / "include/argos3/core/control_interface/ci_controller.h").exists():
            return p
    return None


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    d = tmp_path_factory.mktemp("argos-generated")
    for model in ("models/ch4/sleep.endo", "models/ch5/hibas.endo"):
        m = endocrine.load_model(ROOT / model)
        (d / f"{m.name}.h").write_text(generate_c(m)[0])
    return d


def compile_one(src, include_args, tmp_path):
    res = subprocess.run([CXX, *CXXFLAGS, *include_args, f"-I{ARGOS}", "-c", "-o", str(tmp_path / (src + ".o")),
                          str(ARGOS / src)], capture_output=True, text=True)
    assert res.returncode == 0, f"{src}:\n{res.stderr}"


@needs_cxx
@pytest.mark.parametrize("src", SOURCES)
def test_compiles_against_the_stub(src, generated, tmp_path):
    compile_one(src, [f"-I{ARGOS / 'stub'}", f"-I{generated}"], tmp_path)


@needs_cxx
@pytest.mark.parametrize("src", SOURCES)
def test_compiles_against_argos(src, generated, tmp_path):
    prefix = argos_prefix()
    if prefix is None:
        pytest.skip("ARGoS is not installed here (set ARGOS_PREFIX or put argos3 on PATH)")
    # ARGoS built with Lua includes <lua.h>: Debian keeps it under /usr/include/lua5.x
    lua = [f"-isystem{d}" for d in sorted(Path("/usr/include").glob("lua5.*"))]
    compile_one(src, [f"-isystem{prefix / 'include'}", *lua, f"-I{generated}"], tmp_path)


@needs_cxx
def test_stub_is_needed_without_argos(generated, tmp_path):
    """Without the stub (and no ARGoS on the include path) the compile fails: the test above
    really compiles the ARGoS-facing code, not an empty file."""
    if argos_prefix() is not None and Path("/usr/include/argos3").exists():
        pytest.skip("ARGoS is installed system-wide")
    res = subprocess.run([CXX, *CXXFLAGS, f"-I{generated}", f"-I{ARGOS}", "-fsyntax-only",
                          str(ARGOS / "sleep_controller.cpp")], capture_output=True, text=True)
    assert res.returncode != 0 and "argos3/" in res.stderr


@pytest.mark.parametrize("model, src", [("models/ch4/sleep.endo", "sleep_controller.cpp"),
                                        ("models/ch5/hibas.endo", "hibas_controller.cpp")])
def test_controller_follows_the_model(model, src):
    """The include is the name `endocrine compile` gives the header, every state of the model
    is named in the order of its index, and every state selects a behaviour."""
    m = endocrine.load_model(ROOT / model)
    text = (ARGOS / src).read_text()
    assert f'#include "{m.name}.h"' in text
    names = re.search(r"kNames\[[A-Z_]+\] = \{([^}]*)\}", text).group(1)
    assert [n.strip().strip('"') for n in names.split(",")] == [s.name for s in m.states]
    prefix = m.name.upper()
    for s in m.states:
        assert re.search(rf"case {prefix}_STATE_{s.name.upper()}:", text), f"state {s.name} selects no behaviour"


def test_controller_bug_fixes():
    """issue 12: LOGERR has its header, the ring's range is stated as 0.1 m, REST stops the
    wheels through the behaviour code (which records the stop)."""
    base = (ARGOS / "endocrine_footbot.h").read_text()
    assert "argos3/core/utility/logging/argos_log.h" in base
    assert "50 cm" not in (ARGOS / "sleep_controller.cpp").read_text()
    body = (ARGOS / "endocrine_footbot.cpp").read_text()
    idle = body[body.index("case IDLE:"):]
    assert "m_fLeft = m_fRight = 0.0" in idle


def registered(tag_kind):
    tags = set()
    for src in SOURCES:
        tags |= set(re.findall(rf'{tag_kind}\(\w+, "([\w]+)"\)', (ARGOS / src).read_text()))
    return tags


def test_octagon_experiment_matches_the_scenario():
    sc = tomllib.loads((ROOT / "models/ch4/scenarios/octagon.toml").read_text())
    root = ET.parse(ARGOS / "sleep_octagon.argos").getroot()
    exp = root.find("framework/experiment")
    assert float(exp.get("length")) * float(exp.get("ticks_per_second")) == sc["ticks"]
    ctl = root.find("controllers")[0]
    assert ctl.tag in registered("REGISTER_CONTROLLER")
    assert float(ctl.find("params/behaviour").get("max_speed")) == sc["robots"]["speed"]
    lf = root.find("loop_functions")
    assert lf.get("label") in registered("REGISTER_LOOP_FUNCTIONS")
    f = lf.find("foraging")
    assert float(f.get("apothem")) * 2 == sc["boundary"]["octagon"][2]
    assert [float(v) for v in f.get("nest").split(",")] == sc["regions"][0]["rect"]
    assert int(f.get("area0_items")) == sc["items"]["count"]
    assert [float(v) for v in f.get("area0_rect").split(",")] == sc["items"]["place"][0]
    assert float(f.get("item_value")) == sc["items"]["value"]
    assert float(f.get("camera_range")) == sc["sensors"]["camera"]
    for key in ("forward", "turning", "stationary", "carrying"):
        assert float(f.get(f"energy_{key}")) == sc["energy"][key]
    ent = root.find("arena/distribute/entity")
    assert int(ent.get("quantity")) == sc["robots"]["count"]
    pos = root.find("arena/distribute/position")
    lo = [float(v) for v in pos.get("min").split(",")][:2]
    hi = [float(v) for v in pos.get("max").split(",")][:2]
    assert lo + hi == sc["robots"]["start"]
    walls = [b for b in root.find("arena").findall("box") if b.get("id").startswith("wall_")]
    assert len(walls) == 8
    assert float(ctl.find("params/behaviour").get("avoid_range")) == sc["sensors"]["avoid_range"]


def test_two_area_experiment_matches_the_scenario():
    sc = tomllib.loads((ROOT / "models/ch5/scenarios/two_area.toml").read_text())
    root = ET.parse(ARGOS / "hibas_two_area.argos").getroot()
    exp = root.find("framework/experiment")
    assert float(exp.get("length")) * float(exp.get("ticks_per_second")) == sc["ticks"]
    ctls = root.find("controllers")
    assert {c.tag for c in ctls} <= registered("REGISTER_CONTROLLER")
    f = root.find("loop_functions/foraging")
    regions = {r["name"]: r["rect"] for r in sc["regions"]}
    assert [float(v) for v in f.get("nest").split(",")] == regions["nest"]
    assert int(f.get("area0_items")) == sc["items"]["per_region"]["grass"]
    assert int(f.get("area1_items")) == sc["items"]["per_region"]["wood"]
    assert (f.get("respawn") == "true") == sc["items"]["respawn"]
    counts = {e.find("foot-bot/controller").get("config"): int(e.get("quantity"))
              for e in root.find("arena").iter("entity")}
    assert counts == {"hibas_wood": sc["robots"]["types"]["wood_wheel"]["count"],
                      "hibas_grass": sc["robots"]["types"]["grass_wheel"]["count"]}
    speeds = {c.get("id"): c.find("params/wheels") for c in ctls}
    for cid, typ in (("hibas_wood", "wood_wheel"), ("hibas_grass", "grass_wheel")):
        fs = sc["robots"]["types"][typ]["floor_speed"]
        assert float(speeds[cid].get("area0")) == fs["grass"]
        assert float(speeds[cid].get("area1")) == fs["wood"]
    for e in root.find("arena").iter("foot-bot"):
        # a message is HIBAS_AREA_SIZE + 1 doubles
        assert int(e.get("rab_data_size")) == 8 * 3
        assert float(e.get("rab_range")) == sc["sensors"]["rab"]
    for c in ctls:
        assert float(c.find("params/behaviour").get("avoid_range")) == sc["sensors"]["avoid_range"]
        # no model parameter pinned: the model's defaults apply (run_reading.py sets readings)
        assert not c.find("params/model").attrib


# ---- endocrine compile --target argos ----

@pytest.mark.parametrize("model", ["models/ch4/sleep.endo", "models/ch4/timer.endo", "models/ch5/hibas.endo",
                                   "models/ch5/random_baseline.endo"])
def test_target_argos_writes_a_plugin(model, tmp_path):
    from endocrine.backend.argos import SUPPORT_FILES
    out = tmp_path / "plugin"
    code, _, err = run_cli("compile", str(ROOT / model), "--target", "argos", "-o", str(out))
    assert code == 0, err
    m = endocrine.load_model(ROOT / model)
    names = {p.name for p in out.iterdir()}
    assert names == set(SUPPORT_FILES) | {f"{m.name}.h", f"{m.name}_controller.cpp", "CMakeLists.txt"}
    src = (out / f"{m.name}_controller.cpp").read_text()
    for s in m.states:   # every state selects a behaviour
        assert f"case {m.name.upper()}_STATE_{s.name.upper()}:" in src
    for q in m.params:   # every parameter can be set from the .argos file
        assert f'"{q.name}"' in src
    for i in m.inputs:   # every input is computed
        assert f"in.{i.name} = " in src
    assert (out / "endocrine_footbot.cpp").read_text() == (ARGOS / "endocrine_footbot.cpp").read_text()
    if CXX is not None:
        # against the stub always; against ARGoS's own headers where it is installed
        prefix = argos_prefix()
        apis = [[f"-I{ARGOS / 'stub'}"]]
        if prefix is not None:
            apis.append([f"-isystem{prefix / 'include'}",
                         *[f"-isystem{d}" for d in sorted(Path("/usr/include").glob("lua5.*"))]])
        for api in apis:
            for cpp in sorted(out.glob("*.cpp")):
                res = subprocess.run([CXX, *CXXFLAGS, *api, f"-I{out}", "-c", "-o",
                                      str(tmp_path / (cpp.name + ".o")), str(cpp)], capture_output=True, text=True)
                assert res.returncode == 0, f"{cpp.name}:\n{res.stderr}"


def test_target_argos_refuses_what_the_footbot_cannot_give(tmp_path):
    out = tmp_path / "plugin"
    code, _, err = run_cli("compile", str(ROOT / "models/ch6/speed.endo"), "--target", "argos", "-o", str(out))
    assert code == 1
    assert "cannot provide input 'demand' (float)" in err and "Traceback" not in err
    assert not out.exists()   # nothing half-written


def test_target_argos_needs_a_directory(tmp_path):
    code, _, err = run_cli("compile", str(ROOT / "models/ch4/sleep.endo"), "--target", "argos")
    assert code == 2 and "-o DIR" in err
    f = tmp_path / "file.txt"
    f.write_text("x")
    code, _, err = run_cli("compile", str(ROOT / "models/ch4/sleep.endo"), "--target", "argos", "-o", str(f))
    assert code == 2 and "is a file" in err


# ---- examples/argos/run_reading.py: a model run in ARGoS with parameter overrides ----

def reading_main(args, capsys):
    import importlib.util
    spec = importlib.util.spec_from_file_location("run_reading", ARGOS / "run_reading.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    try:
        code = mod.main([str(a) for a in args])
    except SystemExit as e:
        code = e.code
    out = capsys.readouterr()
    return code, out.out, out.err


def test_run_reading_writes_the_overrides(tmp_path, capsys):
    code, out, err = reading_main([ARGOS / "sleep_octagon.argos", "--param", "gamma_A=0.1", "-s", "7",
                                   "-o", tmp_path, "--dry-run"], capsys)
    assert code == 0, err
    assert "gamma_A=0.1" in out
    root = ET.parse(tmp_path / "run_7.argos").getroot()
    assert root.find("framework/experiment").get("random_seed") == "7"
    ctl = root.find("controllers")[0]
    # the generated controller, which reads every parameter the model declares
    assert ctl.tag == "endocrine_sleep_arbitration_controller"
    assert ctl.find("params/model").attrib == {"gamma_A": "0.1"}
    f = root.find("loop_functions/foraging")
    assert f.get("summary") == str(tmp_path / "summary.csv")
    assert f.get("timeseries") == str(tmp_path / "timeseries_7.csv")
    assert ctl.get("library") == root.find("loop_functions").get("library")


def test_run_reading_two_controllers_and_messages(tmp_path, capsys):
    code, out, err = reading_main([ARGOS / "hibas_two_area.argos", "-p", "return_on_any=false",
                                   "--attr", "behaviour.avoid_range=0.1", "-o", tmp_path, "--dry-run"], capsys)
    assert code == 0, err
    root = ET.parse(tmp_path / "run_1.argos").getroot()
    ctls = list(root.find("controllers"))
    assert {c.tag for c in ctls} == {"endocrine_hibas_controller"} and len(ctls) == 2
    for c in ctls:
        assert c.find("params/model").get("return_on_any") == "0"
        assert c.find("params/behaviour").get("avoid_range") == "0.1"
    m = endocrine.load_model(ROOT / "models/ch5/hibas.endo")
    size = 8 * sum(2 if em.family else 1 for em in m.emits)   # the family `area` has 2 members here
    assert {fb.get("rab_data_size") for fb in root.iter("foot-bot")} == {str(size)}


def test_run_reading_refuses_an_unknown_parameter(tmp_path, capsys):
    code, out, err = reading_main([ARGOS / "sleep_octagon.argos", "--param", "gama_A=0.1", "-o", tmp_path,
                                   "--dry-run"], capsys)
    assert code == 2
    assert "has no parameter 'gama_A'" in err and "gamma_A" in err and "Traceback" not in err
    assert not (tmp_path / "run_1.argos").exists()
    code, out, err = reading_main([ARGOS / "sleep_octagon.argos", "--param", "gamma_A", "-o", tmp_path,
                                   "--dry-run"], capsys)
    assert code == 2 and "NAME=VALUE" in err


def test_run_reading_from_a_readings_file(tmp_path, capsys):
    rf = tmp_path / "readings.toml"
    rf.write_text("""
[[reading]]
name = "default"
default = true
params = {}
set = {}

[[reading]]
name = "weaker_avoidance"
params = { gamma_A = 0.1, estim_mode = 1 }
set = { "sensors.avoid_range" = 0.1 }

[[reading]]
name = "odd_key"
params = {}
set = { "demand.target_items" = 50 }
""")
    code, out, err = reading_main([ARGOS / "sleep_octagon.argos", "--reading", f"{rf}:weaker_avoidance",
                                   "-o", tmp_path / "a", "--dry-run"], capsys)
    assert code == 0, err
    assert "estim_mode" in out          # not declared by the sleep model: skipped, and said so
    ctl = ET.parse(tmp_path / "a/run_1.argos").getroot().find("controllers")[0]
    assert ctl.find("params/model").attrib == {"gamma_A": "0.1"}
    assert ctl.find("params/behaviour").get("avoid_range") == "0.1"
    code, out, err = reading_main([ARGOS / "sleep_octagon.argos", "--reading", f"{rf}:odd_key",
                                   "-o", tmp_path / "b", "--dry-run"], capsys)
    assert code == 2 and "demand.target_items" in err and "--attr" in err
    code, out, err = reading_main([ARGOS / "sleep_octagon.argos", "--reading", f"{rf}:nope",
                                   "-o", tmp_path / "c", "--dry-run"], capsys)
    assert code == 2 and "no reading named 'nope'" in err and "weaker_avoidance" in err


@pytest.mark.slow
def test_run_reading_in_argos_changes_the_outcome(tmp_path, capsys):
    """One short run (200 s) per value of gamma_A in ARGoS itself: the override reaches the
    controller (the runs differ), and a rerun gives the same numbers."""
    if argos_prefix() is None or shutil.which("cmake") is None:
        pytest.skip("ARGoS is not installed here (set ARGOS_PREFIX or put argos3 on PATH)")
    rows = {}
    for name, extra in (("a", []), ("b", ["--param", "gamma_A=0.01"]), ("a2", [])):
        code, out, err = reading_main([ARGOS / "sleep_octagon.argos", "-n", "1", "--attr", "experiment.length=200",
                                       "--argos-prefix", argos_prefix(), "-o", tmp_path / name, *extra], capsys)
        assert code == 0, err
        import csv
        rows[name] = next(csv.DictReader(open(tmp_path / name / "summary.csv")))
    assert rows["a"] == rows["a2"]
    assert rows["a"]["time_rest_s"] != rows["b"]["time_rest_s"]
