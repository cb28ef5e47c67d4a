"""The engine's data declared once, and the behaviour registry built from sim/host.py.

Adding a behaviour is one function and one declaration: the slow test declares one outside
the engine (tests/fixtures/spin_behaviour.py), compiles the engine with it in a fresh cache
and runs a model whose state uses it."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from endocrine.sim import host
from endocrine.sim.engine import data as D

ROOT = Path(__file__).resolve().parent


def test_slots_are_the_declared_names_in_order():
    assert [D.RF_X, D.RF_Y, D.RF_TH] == [0, 1, 2] and D.FLOAT_FIELDS[D.RF_WEAR].name == "wear"
    assert host.BEHAVIOURS[D.B_IDLE] == "idle" and D.HOST_INPUTS[D.I_SWARM_SIZE] == "swarm_size"
    assert D.METRICS[D.M_CORRECT_PCT] == "correct_pct" and D.STOP_RULES[D.STOP_TARGET] == "target"
    assert D.N_COUNTERS == D.CT_AREA_DELIVERED + D.MAX_AREAS
    # random call sites: named, and no two draws share a value
    used = [s.base + s.stride * a for s in D.RANDOM_SITES for a in range(s.attempts)]
    assert len(used) == len(set(used))


def test_a_replicate_reads_its_fields_by_name():
    """R.x, R.carry, R.active ... are writable views of the declared rows."""
    f, i, b = D.robot_tables(3)
    R = D.Rep(*([f, i, b] + [np.zeros(1)] * (len(D.REP_FIELDS) - 3)))
    R.x[1] = 2.5
    R.active[2] = True
    assert f[D.RF_X, 1] == 2.5 and b[D.RB_ACTIVE, 2] and R.active.dtype == np.bool_
    assert (R.carry == -1).all() and (R.wear == 1.0).all() and np.isnan(R.cam_x).all()


def test_the_kernel_error_record_and_the_tick_are_declared_once():
    """The kinds the targets write into err[3] (numba: 1 NaN, 2 infinite; C: 3 division, 4 family
    sizes, 5 memory) by name; the tick is endocrine.style's (a base module the figures read)."""
    from endocrine import style
    assert (D.KE_ROBOT, D.KE_TICK, D.KE_VALUE, D.KE_KIND) == (0, 1, 2, 3)
    assert (D.KERR_NONE, D.KERR_NAN, D.KERR_INF, D.KERR_DIVISION, D.KERR_FAMILIES, D.KERR_MEMORY) == tuple(range(6))
    assert D.TICK_S is style.SIM_TICK_S
    assert "stop_tick" not in [c[0] for c in D.COUNTERS]


def test_borrowed_arrays_are_the_same_memory_without_reference_counts():
    """core.borrowed: the tick loop's arrays with null memory records; a borrowed view reads and
    writes the caller's array, in a tuple too."""
    from numba import njit
    from endocrine.sim.engine.core import borrowed

    @njit
    def poke(t):
        b = borrowed(t)
        b[0][1] = 7.0
        return b[0].sum() + b[1]

    a = np.zeros(3)
    assert poke((a, 2.0)) == 9.0 and a[1] == 7.0


def test_the_loop_signature_is_cached_by_the_arguments_shapes():
    """compiled_loop keys its cache by what Numba's types depend on, so that a differently typed
    argument is never served another signature's loop."""
    from endocrine.sim.engine.loop import _shape_key
    a = np.zeros((2, 3))
    assert _shape_key(a) == _shape_key(np.ones((2, 3)))
    ro = np.zeros((2, 3))
    ro.flags.writeable = False
    for other in (np.zeros((2, 3), np.float32), np.zeros(3), np.asfortranarray(np.zeros((3, 2)).T), a[:, ::2], ro):
        assert _shape_key(other) != _shape_key(a)
    assert _shape_key((a, 1)) != _shape_key((a, 1.0)) and _shape_key(2 ** 63) != _shape_key(1)


def test_declaring_a_behaviour_after_the_engine_loaded_is_refused():
    import endocrine.sim.engine.loop  # noqa: F401
    with pytest.raises(RuntimeError, match="before the engine is imported"):
        host.declare_behaviour(host.Behaviour("late", "too late", ("foraging",), fn="spin_behaviour:spin"))


SCRIPT = r'''
import json, sys, tempfile
from pathlib import Path
from endocrine.sim import host
host.declare_behaviour(host.Behaviour("spin", "turn on the spot", ("foraging",), fn="spin_behaviour:spin"))
# the checker reads the profiles generated from the declarations
import endocrine.lang.profiles as P
d = Path(tempfile.mkdtemp())
host.write_profiles(d)
P.PROFILE_DIR = d
P.load_profile.cache_clear()
import endocrine
from endocrine.sim.runner import Simulation
from endocrine.sim.scenario import Scenario
model = Path(d) / "spin.endo"
model.write_text("model spinner \"spins\" host foraging\ninput collision: bool\nstates { turn: spin }\ninitial turn\n")
ctl = endocrine.compile_model(model)
sc = Scenario.model_validate({"name": "s", "ticks": 20, "sample_every": 10, "boundary": {"rect": [0, 0, 10, 10]},
                              "robots": {"count": 3, "start": [1, 1, 9, 9]}, "sensors": {"rab": 0.0}})
sim = Simulation(ctl, sc)
R0, _, _ = sim._replicate_arrays(0, 1)
r = sim.run_replicate(0, 1, path_every=1)
from endocrine.sim.engine import data as D
print(json.dumps({"id": host.BEHAVIOURS.index("spin"), "B_SPIN": D.B_SPIN, "x0": R0.x[:3].tolist(),
                  "x": r.paths[r.stop_tick - 1, :3, 0].tolist(), "th0": R0.th[:3].tolist(), "turn": sim.settings.turn,
                  "turning": r.jam["turning_pct"], "stop": r.stop_tick}))
'''


@pytest.mark.slow
def test_a_behaviour_declared_in_a_test_is_compiled_in_and_runs(tmp_path):
    """One function (tests/fixtures/spin_behaviour.py) and one declaration: the engine compiles
    it into its registry (a fresh cache, keyed with the behaviour's module) and a model's state
    runs it: the robots stay where they are and turn by the turn rate every tick."""
    env = dict(os.environ, ENDOCRINE_CACHE_DIR=str(tmp_path / "cache"),
               PYTHONPATH=os.pathsep.join([str(ROOT / "fixtures"), os.environ.get("PYTHONPATH", "")]))
    p = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=1200)
    assert p.returncode == 0, p.stderr[-3000:]
    out = json.loads(p.stdout.strip().splitlines()[-1])
    assert out["id"] == out["B_SPIN"] == len(host.BEHAVIOURS)
    assert out["x"] == out["x0"] and out["stop"] == 20
    # not moving and not wanting to: no jam figure either
    assert out["turning"] == 0.0
