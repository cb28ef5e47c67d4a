"""The C99 target: compiles cleanly, links with other models, matches the reference."""
import subprocess

import numpy as np
import pytest

import endocrine
from endocrine.backend.c import generate_c
from endocrine.backend.c_build import CFLAGS, c_compiler, resource_report
from endocrine.backend.verify import verify
from conftest import MODELS, ROOT, check_golden, every_model, run_cli

CC = c_compiler()
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler on this machine (set CC or install gcc)")
FIXTURES = sorted((ROOT / "tests/fixtures/check/valid").glob("*.endo"))



def header_of(path):
    return generate_c(endocrine.load_model(path))[0]


def compile_c(tmp_path, files: dict[str, str], main: str, extra=()):
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    (tmp_path / "main.c").write_text(main)
    exe = tmp_path / "a.out"
    res = subprocess.run([CC, *CFLAGS, *extra, "-o", str(exe), str(tmp_path / "main.c"), "-lm"],
                         capture_output=True, text=True, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    return exe


@needs_cc
@pytest.mark.parametrize("path", every_model(MODELS + FIXTURES))
def test_header_compiles_with_werror(path, tmp_path):
    m = endocrine.load_model(path)
    p = generate_c(m)[0]
    name = m.name
    exe = compile_c(tmp_path, {f"{name}.h": p}, f'''#include "{name}.h"
#include <stdio.h>
int main(void) {{
    {name}_params p; {name}_state s; {name}_inputs in = {{0}}; {name}_outputs out; {name}_message em;
    {name}_default_params(&p);
    {name}_init(&s, &p, 42u);
    for (int t = 0; t < 10; ++t) if ({name}_step(&s, &p, &in, NULL, 0, t, &out, &em) != 0) return 1;
    printf("%d\\n", (int)out.state);
    return 0;
}}
''')
    assert subprocess.run([str(exe)], capture_output=True).returncode == 0


@needs_cc
@pytest.mark.parametrize("path", every_model(MODELS + FIXTURES))
def test_c_matches_reference(path):
    rep = verify(endocrine.load_model(path), "c", robots=10, ticks=200, seed=4)
    assert rep.ok, rep.table()


@needs_cc
def test_verify_cli_target_c():
    code, out, err = run_cli("verify", "models/ch5/hibas.endo", "--target", "c", "--ticks", "50", "--family", "area=2")
    assert code == 0, out + err
    assert out.strip().endswith("OK")


@needs_cc
def test_two_models_link_into_one_program(tmp_path):
    main = '''#include "sleep_arbitration.h"
#include "hibas.h"
int main(void) {
    sleep_arbitration_params p1; sleep_arbitration_state s1; sleep_arbitration_inputs i1 = {0};
    sleep_arbitration_outputs o1; sleep_arbitration_message e1;
    hibas_params p2; hibas_state s2; hibas_inputs i2 = {0}; hibas_outputs o2; hibas_message e2;
    hibas_received r[1];
    sleep_arbitration_default_params(&p1); sleep_arbitration_init(&s1, &p1, 1u);
    hibas_default_params(&p2); hibas_init(&s2, &p2, 2u);
    i1.avoiding = 1.0;
    r[0].fields = e2; r[0].distance = 50.0; r[0].bearing = 0.3;
    for (int t = 0; t < 5; ++t) {
        if (sleep_arbitration_step(&s1, &p1, &i1, NULL, 0, t, &o1, &e1)) return 1;
        if (hibas_step(&s2, &p2, &i2, t ? r : NULL, t ? 1 : 0, t, &o2, &e2)) return 1;
        r[0].fields = e2;
    }
    return s1.avoidance > 0.9 && s1.avoidance < 1.0 ? 0 : 2;   /* 0.2 * (1 + .999 + ... ) over 5 ticks */
}
'''
    exe = compile_c(tmp_path, {"sleep_arbitration.h": header_of(ROOT / "models/ch4/sleep.endo"),
                               "hibas.h": header_of(ROOT / "models/ch5/hibas.endo")}, main, ["-DHIBAS_AREA_SIZE=2"])
    assert subprocess.run([str(exe)]).returncode == 0


@needs_cc
def test_struct_sizes_match_the_report(tmp_path):
    m = endocrine.load_model(ROOT / "models/ch5/hibas.endo")
    rep = resource_report(m, {"area": 3})
    exe = compile_c(tmp_path, {"hibas.h": generate_c(m)[0]}, '''#include "hibas.h"
#include <stdio.h>
int main(void) { printf("%zu %zu\\n", sizeof(hibas_state), sizeof(hibas_message)); return 0; }
''')
    out = subprocess.run([str(exe)], capture_output=True, text=True).stdout.split()
    assert [int(x) for x in out] == [rep["c"]["state_bytes_per_robot"], rep["c"]["message_bytes"]]


@needs_cc
def test_division_by_zero_returns_where_it_happened(tmp_path):
    src = tmp_path / "div.endo"
    src.write_text("model div host foraging\ninput demand: float\nlet ratio = 1 / demand\noutput speed = clamp(ratio, 0, 50)\n")
    m = endocrine.check_file(src).model
    exe = compile_c(tmp_path, {"div.h": generate_c(m)[0]}, r'''#include "div.h"
#include <stdio.h>
int main(void) {
    div_params p; div_state s; div_inputs in; div_outputs o; div_message e;
    div_default_params(&p); div_init(&s, &p, 1u);
    in.demand = 2.0;
    if (div_step(&s, &p, &in, NULL, 0, 0, &o, &e) != 0 || o.speed != 0.5) return 9;
    in.demand = 0.0;
    int code = div_step(&s, &p, &in, NULL, 0, 1, &o, &e);
    printf("%s\n", div_error_where(code));
    return code;
}
''')
    res = subprocess.run([str(exe)], capture_output=True, text=True)
    assert res.returncode == 1                                  # error code 1: the first division site
    assert res.stdout.strip() == f"{src}:3:17"


def test_names_are_prefixed_and_mangled():
    res = endocrine.check_text('model int host foraging\ninput avoiding: bool\nparam double = 0.5\n'
                               'hormone _x in 0..1 { decay double stimulus avoiding }\noutput speed = _x\n', "kw.endo")
    assert res.ok
    text = generate_c(res.model)[0]
    # docs/language.md, "Names in generated code": reserved names become u<k>_<name>
    assert "typedef struct" in text and "u0_int_params" in text and " double u0_double;" in text
    assert " double u1_x;" in text


def test_golden_c_header(update_golden):
    text = header_of(ROOT / "tests/fixtures/check/valid/modules/speedy.endo")
    text = text.replace(str(ROOT) + "/", "")
    path = ROOT / "tests/golden/speedy.h.txt"
    check_golden(path, text, update_golden)


def test_compile_target_c_and_report(tmp_path):
    out = tmp_path / "sleep.h"
    code, _, err = run_cli("compile", "models/ch4/sleep.endo", "--target", "c", "-o", out, "--report")
    assert code == 0
    assert "sleep_arbitration_step" in out.read_text()
    assert "bytes of state per robot" in err and "operations per tick" in err


def test_mesa_example_matches_reference(monkeypatch):
    pytest.importorskip("mesa")
    monkeypatch.syspath_prepend(str(ROOT / "examples"))
    import mesa_sleep
    model = mesa_sleep.main(300)
    ref = endocrine.compile_model(ROOT / "models/ch4/sleep.endo", target="reference")
    st = ref.init(n_robots=len(model.robots), seed=1)
    for inputs in model.inputs_log:
        ref.step(st, inputs)
    for h in ("avoidance", "hunger", "sleep"):
        np.testing.assert_allclose(model.state.hormone(h), st.hormone(h), rtol=1e-12, atol=0)
    assert (model.state.state == st.state).all()
    assert len(model.inputs_log) == 300


@needs_cc
@pytest.mark.parametrize("path", MODELS[::3] + FIXTURES, ids=lambda p: p.stem)
def test_report_sizes_are_sizeof(path, tmp_path):
    """Every struct size in --report is the compiler's sizeof, with and without messages."""
    m = endocrine.load_model(path)
    rep = resource_report(m)["c"]
    p = generate_c(m)[0]
    from endocrine.backend.names import cname
    n = cname(m.name)
    exe = compile_c(tmp_path, {"m.h": p}, f'''#include "m.h"
#include <stdio.h>
int main(void) {{ printf("%zu %zu %zu %zu %zu\\n", sizeof({n}_state), sizeof({n}_message), sizeof({n}_received),
                        sizeof({n}_inputs), sizeof({n}_params)); return 0; }}
''')
    out = subprocess.run([str(exe)], capture_output=True, text=True).stdout.split()
    assert [int(x) for x in out] == [rep["state_bytes_per_robot"], rep["message_bytes"], rep["received_entry_bytes"],
                                    rep["inputs_bytes"], rep["params_bytes"]]


def test_report_ops_grow_with_family_sizes_and_sizes_are_bounded():
    m = endocrine.load_model(ROOT / "models/ch5/hibas.endo")
    small, large = resource_report(m, {"area": 2})["c"], resource_report(m, {"area": 8})["c"]
    assert large["ops_per_tick"] > small["ops_per_tick"] and large["state_bytes_per_robot"] > small["state_bytes_per_robot"]
    with pytest.raises(ValueError, match=r"family 'area' needs a whole number of members 1..16"):
        resource_report(m, {"area": 17})
    code, _, err = run_cli("compile", "models/ch5/hibas.endo", "--report", "--family", "area=17")
    assert code == 2 and "1..16" in err
    with pytest.raises(ValueError, match="1..16"):
        endocrine.compile_model(m, target="reference").init(2, families={"area": 17})


@needs_cc
def test_robot_seed_in_c_equals_python(tmp_path):
    from endocrine.backend.runtime import robot_seeds
    m = endocrine.load_model(ROOT / "models/ch4/sleep.endo")
    seeds = [0, 1, 42, 2**32 - 1, 2**32 + 5, 2**63 + 12345]
    calls = "\n".join(f'    for (uint64_t i = 0; i < 5; ++i) printf("%llu\\n", (unsigned long long)'
                      f'sleep_arbitration_replicate_robot_seed(UINT64_C({s}), {k}, i));'
                      for s in seeds for k in (0, 3))
    exe = compile_c(tmp_path, {"s.h": generate_c(m)[0]}, f'''#include "s.h"
#include <stdio.h>
int main(void) {{
{calls}
    return sleep_arbitration_robot_seed(7, 2) == sleep_arbitration_replicate_robot_seed(7, 0, 2) ? 0 : 1;
}}
''')
    res = subprocess.run([str(exe)], capture_output=True, text=True)
    assert res.returncode == 0
    got = [int(x) for x in res.stdout.split()]
    want = []
    for s in seeds:
        for k in (0, 3):
            want += [int(v) & (2**64 - 1) for v in robot_seeds(s, 5, 4)[k * 5:(k + 1) * 5]]
    assert got == want


@needs_cc
def test_check_inputs_makes_pythons_checks(tmp_path):
    m = endocrine.load_model(ROOT / "models/ch5/hibas.endo")
    names = [s.name for s in endocrine.backend.layout.layout_of(m).X]
    floor = names.index("floor") + 1
    bool_in = next(k for k, s in enumerate(endocrine.backend.layout.layout_of(m).X) if s.dtype == "bool")
    bname = names[bool_in]
    exe = compile_c(tmp_path, {"h.h": generate_c(m)[0]}, f'''#include "h.h"
#include <stdio.h>
int main(void) {{
    hibas_inputs in = {{0}};
    printf("%d ", hibas_check_inputs(&in));
    in.{bname} = 0.5; printf("%d ", hibas_check_inputs(&in)); in.{bname} = 1.0;
    in.floor = 3; printf("%d ", hibas_check_inputs(&in)); in.floor = -1; printf("%d ", hibas_check_inputs(&in));
    in.floor = 2; printf("%d\\n", hibas_check_inputs(&in));
    return 0;
}}
''', ["-DHIBAS_AREA_SIZE=3"])
    out = subprocess.run([str(exe)], capture_output=True, text=True).stdout.split()
    assert out == ["0", str(bool_in + 1), str(floor), str(floor), "0"]


def test_int_inputs_are_typed_int():
    m = endocrine.load_model(ROOT / "models/ch3/system2.endo")
    assert "    int32_t swarm_size;" in generate_c(m)[0]
    ctl = endocrine.compile_model(m, target="reference")
    inputs = {s.name: np.zeros(2) for s in ctl.layout.inputs}
    with pytest.raises(ValueError, match="input 'swarm_size' is int: values must be whole numbers"):
        ctl.step(ctl.init(2), {**inputs, "swarm_size": np.array([5.0, 5.5])})
    ctl.step(ctl.init(2), {**inputs, "swarm_size": np.array([5.0, 6.0])})
