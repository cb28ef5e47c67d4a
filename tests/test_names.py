"""Names that cannot collide, text that cannot escape (docs/language.md, "Names in generated code").

Models a new user might write: names that are C macros or keywords, names that an escape
scheme could merge, docs and import paths made to break out of a comment."""
import shutil
import subprocess

import numpy as np
import pytest

import endocrine
from endocrine.backend.c import generate_c
from endocrine.backend.names import c_comment, c_string, cname
from endocrine.backend.numba import generate
from endocrine.backend.verify import verify
from conftest import MODELS, ROOT

CC, CXX, CLANG = shutil.which("gcc") or shutil.which("cc"), shutil.which("g++"), shutil.which("clang")
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler")
FIXTURES = sorted((ROOT / "tests/fixtures/check/valid").glob("*.endo"))

HOSTILE = '''model new "a */ model /* doc"
host foraging
param INFINITY = 0.5 "*/ double injected[1000]; /*"
param static = 0.2
param ustatic = 0.3
param class = 0.1
param NULL = 0.9
param c0 = 2
param u0_static = 0.4
input avoiding: bool
input delivered: bool
hormone seed in 0..250 { decay INFINITY stimulus static * avoiding + ustatic + class + u0_static }
hormone state in 0..10 { decay NULL stimulus c0 * delivered }
let unused = seed * 2
let errno = seed + state
output speed = clamp(errno, 0, 10)
'''


@pytest.fixture(autouse=True)
def private_cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("ENDOCRINE_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "kernel-cache"))


def hostile(tmp_path):
    p = tmp_path / "hostile.endo"
    p.write_text(HOSTILE)
    res = endocrine.check_file(p)
    assert res.ok, [d.message for d in res.diagnostics]
    return res.model


def test_the_c_mapping_is_one_to_one():
    names = ["static", "ustatic", "u0_static", "u0_u0_static", "_x", "u1_x", "__x", "x", "INFINITY", "NULL",
             "seed", "state", "c0", "c", "prev_x", "class", "new", "int32_t", "errno", "A", "a"]
    out = [cname(n) for n in names]
    assert len(set(out)) == len(out)
    assert cname("static") == "u0_static" and cname("ustatic") == "ustatic" and cname("_x") == "u1_x"
    assert not any(o.startswith("_") or "__" in o for o in out)


def test_text_cannot_leave_a_comment_or_string():
    assert "*/" not in c_comment("a */ b") and "\n" not in c_comment("a\nb") and "??" not in c_comment("??/")
    assert c_string('a"b\\c??/\n') == '"a\\"b\\\\c\\?\\?/\\?"'


@needs_cc
@pytest.mark.parametrize("compiler", ["c99", "c++11"])
def test_hostile_names_compile_and_docs_stay_comments(tmp_path, compiler):
    m = hostile(tmp_path)
    header = generate_c(m)[0]
    assert "injected[1000];" not in header.replace("* / double injected[1000]; / *", "")
    (tmp_path / "new.h").write_text(header)
    cc = CC if compiler == "c99" else CXX
    if cc is None:
        pytest.skip("no C++ compiler")
    src = tmp_path / ("main.c" if compiler == "c99" else "main.cpp")
    src.write_text('#include "new.h"\n#include <stdio.h>\n#include <stdlib.h>\nint main(void) {\n'
                   '    u0_new_params p; u0_new_state s; u0_new_inputs in; u0_new_outputs o; u0_new_message e;\n'
                   '    u0_new_default_params(&p); u0_new_init(&s, &p, 1u);\n'
                   '    in.avoiding = 1.0; in.delivered = 0.0;\n'
                   '    if (u0_new_step(&s, &p, &in, NULL, 0, 0, &o, &e)) return 1;\n'
                   '    printf("%.17g %d\\n", s.u0_seed, (int)sizeof(u0_new_params));\n    return 0;\n}\n')
    flags = ["-std=c99", "-pedantic"] if compiler == "c99" else ["-std=c++11"]
    exe = tmp_path / "a.out"
    res = subprocess.run([cc, *flags, "-Wall", "-Wextra", "-Werror", "-o", str(exe), str(src), "-lm"],
                         capture_output=True, text=True, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    value, size = subprocess.run([str(exe)], capture_output=True, text=True).stdout.split()
    assert float(value) == pytest.approx(0.2 + 0.3 + 0.1 + 0.4)
    assert int(size) == 8 * 7            # seven parameters, no injected member


@pytest.mark.parametrize("target", ["numba", "c", "jax", "reference"])
def test_hostile_names_verify(tmp_path, target):
    if target == "c" and CC is None:
        pytest.skip("no C compiler")
    if target == "jax":
        pytest.importorskip("jax", reason="JAX is not installed (pip install 'endocrine[jax]')")
    rep = verify(hostile(tmp_path), target, robots=6, ticks=40)
    assert rep.ok, rep.table()


def test_an_import_path_with_a_newline_stays_in_its_comment(tmp_path):
    evil = tmp_path / "x\nraise SystemExit('injected')\n#"
    evil.mkdir()
    (evil / "mod.endo").write_text("model mod\ninput avoiding: bool\nhormone a in 0..1 { decay 0.5 stimulus avoiding }\n")
    main = tmp_path / "main.endo"
    main.write_text(f'model main host foraging\nimport "{evil.name.encode("unicode_escape").decode()}/mod.endo"\n'
                    "output speed = a\n")
    res = endocrine.check_file(main)
    if not res.ok:     # the language may refuse such a path; then nothing reaches generated code at all
        pytest.skip("import paths with a newline are refused: " + res.diagnostics[0].message)
    src = generate(res.model)[0]
    assert "\nraise SystemExit" not in src
    ctl = endocrine.compile_model(res.model)          # loads the module: nothing runs
    st = ctl.init(2)
    ctl.step(st, {"avoiding": np.array([1, 0])})
    header = generate_c(res.model)[0]
    assert "\nraise SystemExit" not in header


@needs_cc
@pytest.mark.parametrize("path", MODELS + FIXTURES, ids=lambda p: p.stem)
def test_every_header_compiles_as_cpp(path, tmp_path):
    if CXX is None:
        pytest.skip("no C++ compiler")
    m = endocrine.load_model(path)
    (tmp_path / "m.h").write_text(generate_c(m)[0])
    (tmp_path / "m.cpp").write_text('#include "m.h"\nint main() { return 0; }\n')
    res = subprocess.run([CXX, "-std=c++11", "-Wall", "-Wextra", "-Werror", "-c", "m.cpp"], capture_output=True,
                         text=True, cwd=tmp_path)
    assert res.returncode == 0, res.stderr


@pytest.mark.skipif(CLANG is None, reason="clang is not installed")
@pytest.mark.parametrize("path", MODELS[::4] + FIXTURES, ids=lambda p: p.stem)
def test_clang_weverything_finds_nothing_the_header_could_avoid(path, tmp_path):
    m = endocrine.load_model(path)
    (tmp_path / "m.h").write_text(generate_c(m)[0])
    (tmp_path / "m.c").write_text('#include "m.h"\nint main(void) { return 0; }\n')
    # what the header cannot avoid: declarations after statements are C99 (the warning is about C90), and the
    # division guards and the bool checks compare floating-point numbers with 0 and 1 on purpose
    res = subprocess.run([CLANG, "-std=c99", "-Weverything", "-Werror", "-Wno-declaration-after-statement",
                          "-Wno-float-equal", "-c", "m.c"], capture_output=True, text=True, cwd=tmp_path)
    assert res.returncode == 0, res.stderr


@pytest.mark.skipif(CLANG is None, reason="clang is not installed")
def test_clang_weverything_on_the_hostile_names(tmp_path):
    (tmp_path / "new.h").write_text(generate_c(hostile(tmp_path))[0])
    (tmp_path / "m.c").write_text('#include "new.h"\nint main(void) { return 0; }\n')
    res = subprocess.run([CLANG, "-std=c99", "-Weverything", "-Werror", "-Wno-declaration-after-statement",
                          "-Wno-float-equal", "-c", "m.c"], capture_output=True, text=True, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
