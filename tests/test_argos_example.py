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
from endocrine.codegen_c import generate_c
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


# ---- endocrine compile --target argos ----

@pytest.mark.parametrize("model", ["models/ch4/sleep.endo", "models/ch4/timer.endo", "models/ch5/hibas.endo",
                                   "models/ch5/random_baseline.endo"])
def test_target_argos_writes_a_plugin(model, tmp_path):
    from endocrine.target_argos import SUPPORT_FILES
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
