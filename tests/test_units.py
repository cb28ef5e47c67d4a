"""Units (docs/language.md): the host's units in `endocrine profiles`, W608 for an output constant
outside the host's range, durations in seconds (`decay over 60 s`) where the model declares its tick."""
import json
import re

import pytest

from conftest import ROOT, run_cli
from endocrine import check_file, check_text

BASE = """model m
host foraging
{tick}
param H = 250
param window = 60
input avoiding: bool
hormone avoidance in 0..H {{ {decay}  stimulus 0.2 * avoiding }}
states {{ search: random_walk, rest: idle }}
initial search
search -> rest   when avoidance > 10
rest   -> search when avoidance < 5
"""


def _model(decay, tick="tick 0.1 s", name="m.endo"):
    return check_text(BASE.format(tick=tick, decay=decay), name)


def _bare(x):
    """An IR dump without spans (and without the tick length, which no kernel reads)."""
    if isinstance(x, dict):
        return {k: _bare(v) for k, v in x.items() if "span" not in k and k != "tick_s"}
    if isinstance(x, list):
        return [_bare(v) for v in x]
    return x


def _kernel(decay, tick="tick 0.1 s"):
    """What a kernel is made of: the generated source (without its comments, which name the
    file and lines) and the IR it comes from, whose constants fill the parameter vector."""
    from endocrine.backend.numba import generate
    res = _model(decay, tick)
    assert res.ok, [str(d) for d in res.diagnostics]
    src, _ = generate(res.model)
    return ("\n".join(re.sub(r"\s*#.*$", "", line) for line in src.splitlines()),
            _bare(res.model.model_dump(mode="json")))


def test_profiles_show_units_and_ranges():
    code, out, _ = run_cli("profiles")
    assert code == 0
    # the spec, then (since issue 25) what the value means
    assert re.search(r"^    speed\s+float in 0\.\.60 cm/s  \S", out, re.M)
    assert re.search(r"^    speed_now\s+float in 0\.\.60 cm/s  the robot's actual speed$", out, re.M)
    assert re.search(r"^    avoiding\s+bool\s+the robot is avoiding", out, re.M)


def test_output_constant_outside_the_host_range_is_a_warning_with_its_location():
    path = ROOT / "tests/fixtures/check/invalid/output_out_of_range.endo"
    res = check_file(path)
    (d,) = res.diagnostics
    assert res.ok and d.code == "W608" and d.severity == "warning"
    assert d.message == "output 'speed' is 1000 cm/s, outside the host's range 0..60 cm/s"
    assert (d.span.line, d.span.col, d.span.end_col) == (12, 39, 43)      # the constant 1000
    assert d.hint.startswith("host 'foraging' takes 'speed' in 0..60 cm/s")
    code, _, err = run_cli("check", "--no-color", path)
    assert code == 0 and "output_out_of_range.endo:12:39: warning[W608]" in err


@pytest.mark.parametrize("expr, warned", [("30", False), ("60", False), ("-1", True), ("fast", True),
                                          ("if avoiding then 0 else 70", True), ("avoidance", False)])
def test_w608_only_for_constants_outside(expr, warned):
    text = BASE.format(tick="", decay="decay 0.99").replace(
        "param window = 60", "param window = 60\nparam fast = 100") + f"output speed = {expr}\n"
    codes = [d.code for d in check_text(text, "o.endo").diagnostics]
    assert ("W608" in codes) == warned, codes


def test_seconds_and_ticks_give_identical_kernels():
    seconds = _kernel("decay over 60 s")
    assert seconds == _kernel("decay over 600 ticks") == _kernel("decay relevance(600, sat=H)")
    assert seconds == _kernel("decay over 60.0 s")
    # a duration of parameters stays a parameter expression (overridable without recompiling)
    assert _kernel("decay over window s") == _kernel("decay relevance(window / 0.1, sat=H)")
    assert _kernel("decay over 6 s", tick="tick 0.01 s") == seconds
    assert seconds != _kernel("decay over 61 s")
    from endocrine.lang.analysis import const_value
    res = _model("decay over 60 s")
    (h,) = res.model.hormones
    assert const_value(h.decay, {"H": 250.0, "window": 60.0}) == pytest.approx((1 / 250) ** (1 / 600), rel=1e-15)


def test_seconds_without_a_tick_is_an_error_at_the_unit():
    res = _model("decay over 60 s", tick="")
    (d,) = res.errors
    assert d.code == "E513" and (d.span.line, d.span.col) == (7, 43)
    assert "tick 0.1 s" in d.hint and "decay over 600 ticks" in d.hint
    assert _model("decay over 600 ticks", tick="").ok         # ticks need no tick length


@pytest.mark.parametrize("decay, tick, message", [
    ("decay over 60 min", "tick 0.1 s", "'min' is not a unit of time here"),
    ("decay over 60 s", "tick 0 s", "the tick length must be a positive number of seconds"),
    ("decay over 60 s", "tick 1 ticks", "a tick length is written in seconds"),
])
def test_bad_units_are_clear(decay, tick, message):
    res = _model(decay, tick)
    assert not res.ok and [d.code for d in res.errors] == ["E008"] and message in res.errors[0].message


def test_tick_is_still_a_name_elsewhere_and_s_a_state():
    text = """model m
host foraging
tick 0.1 s
input avoiding: bool
memory tick: float = 0 { every: tick + 1 }
hormone a in 0..250 { decay over 60 s  stimulus 0.2 * avoiding }
states { s: random_walk, ticks: idle }
initial s
s -> ticks when a > 10 and tick > 5
ticks -> s when a < 5
"""
    res = check_text(text, "names.endo")
    assert res.ok, [str(d) for d in res.diagnostics]
    assert res.model.tick_s == 0.1


def test_the_ir_has_no_tick_unless_declared():
    assert "tick_s" not in json.loads(_model("decay 0.99", tick="").model.model_dump_json())
    assert json.loads(_model("decay 0.99").model.model_dump_json())["tick_s"] == 0.1


def test_an_import_gives_its_tick_and_conflicting_ticks_are_refused(tmp_path):
    (tmp_path / "mod.endo").write_text("model mod\nhost foraging\ntick 0.1 s\ninput avoiding: bool\n")
    (tmp_path / "other.endo").write_text("model other\nhost foraging\ntick 0.2 s\n")
    body = BASE.format(tick='import "mod.endo"', decay="decay over 60 s").replace("input avoiding: bool\n", "")
    (tmp_path / "a.endo").write_text(body)
    res = check_file(tmp_path / "a.endo")
    assert res.ok and res.model.tick_s == 0.1
    (tmp_path / "b.endo").write_text(body.replace('import "mod.endo"', 'import "mod.endo"\nimport "other.endo"'))
    res = check_file(tmp_path / "b.endo")
    assert [d.code for d in res.errors] == ["E303"] and "0.1 s" in res.errors[0].message


def test_the_simulator_refuses_another_tick_length(tmp_path):
    path = tmp_path / "t.endo"
    path.write_text(BASE.format(tick="tick 0.05 s", decay="decay over 60 s"))
    code, _, err = run_cli("run", path, "--scenario", "ch4/octagon", "--ticks", "10")
    assert code == 1 and "declares a tick of 0.05 s; the simulator's tick is 0.1 s" in err


def test_fmt_keeps_durations():
    from endocrine.lang.fmt import format_text
    text = BASE.format(tick="tick 0.1 s", decay="decay over (window) s")
    assert "tick 0.1 s\n" in format_text(text) and "decay over (window) s" in format_text(text)
