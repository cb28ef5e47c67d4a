"""Composition: imports merge modules; conflicts are errors unless the importer overrides."""
import textwrap

from endocrine import check_file


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text).lstrip())
    return p


def codes(res):
    return [(d.code, d.span.file.rsplit("/", 1)[-1], d.span.line) for d in res.diagnostics]


AVOID = """
    model avoid host foraging
    input avoiding: bool
    hormone avoidance in 0..250 { decay 0.999  stimulus 0.2 * avoiding }
"""


def test_composed_fixture_merges_shared_module():
    res = check_file("tests/fixtures/check/valid/composed.endo")
    assert res.ok and res.diagnostics == []
    m = res.model
    assert sorted(h.name for h in m.hormones) == ["avoidance", "hunger", "sleep", "speed_h"]
    assert [p.name for p in m.params] == ["lambda_A"]
    # the importer's override replaced the module's default
    assert m.params[0].default.value == 0.998
    assert [o.name for o in m.outputs] == ["speed"]
    assert len(m.files) == 4


def test_two_modules_defining_one_hormone_conflict(tmp_path):
    write(tmp_path, "a.endo", AVOID)
    write(tmp_path, "b.endo", """
        model b host foraging
        input avoiding: bool
        hormone avoidance in 0..250 { decay 0.99  stimulus 0.5 * avoiding }
    """)
    top = write(tmp_path, "top.endo", """
        model top host foraging
        import "a.endo"
        import "b.endo"
        output speed = avoidance
    """)
    res = check_file(top)
    assert codes(res) == [("E303", "b.endo", 3)]
    assert "a.endo:3" in res.diagnostics[0].notes[0]
    assert "override" in res.diagnostics[0].hint


def test_importer_override_resolves_conflict(tmp_path):
    write(tmp_path, "a.endo", AVOID)
    write(tmp_path, "b.endo", """
        model b host foraging
        input avoiding: bool
        hormone avoidance in 0..250 { decay 0.99  stimulus 0.5 * avoiding }
    """)
    top = write(tmp_path, "top.endo", """
        model top host foraging
        import "a.endo"
        import "b.endo"
        override hormone avoidance in 0..250 { decay 0.995  stimulus 0.3 * avoiding }
        output speed = avoidance
    """)
    res = check_file(top)
    assert res.ok, codes(res)
    assert res.model.hormones[0].decay.value == 0.995


def test_two_outputs_conflict(tmp_path):
    write(tmp_path, "a.endo", "model a host foraging\noutput speed = 35\n")
    write(tmp_path, "b.endo", "model b host foraging\noutput speed = 40\n")
    top = write(tmp_path, "top.endo", 'model top host foraging\nimport "a.endo"\nimport "b.endo"\n')
    assert codes(check_file(top)) == [("E303", "b.endo", 2)]


def test_two_guards_for_one_transition_conflict(tmp_path):
    states = "input at_nest: bool\nstates { search: random_walk, rest: idle }\ninitial search\n"
    write(tmp_path, "a.endo", "model a host foraging\n" + states +
          "search -> rest when at_nest\nrest -> search when not at_nest\n")
    write(tmp_path, "b.endo", "model b host foraging\n" + states +
          "search -> rest when not at_nest\nrest -> search when at_nest\n")
    top = write(tmp_path, "top.endo", 'model top host foraging\nimport "a.endo"\nimport "b.endo"\n')
    res = check_file(top)
    assert [c for c, _, _ in codes(res)] == ["E304", "E304"]
    fixed = write(tmp_path, "fixed.endo", 'model top host foraging\nimport "a.endo"\nimport "b.endo"\n'
                  "override search -> rest when at_nest\noverride rest -> search when not at_nest\n")
    assert check_file(fixed).ok


def test_redefining_an_import_needs_override(tmp_path):
    write(tmp_path, "a.endo", AVOID)
    top = write(tmp_path, "top.endo", """
        model top host foraging
        import "a.endo"
        input avoiding: bool
        hormone avoidance in 0..10 { decay 0.9 stimulus avoiding }
        output speed = avoidance
    """)
    res = check_file(top)
    # restating the identical input is harmless; a different hormone is not
    assert codes(res) == [("E101", "top.endo", 4)]
    assert "override" in res.diagnostics[0].hint


def test_override_of_nothing(tmp_path):
    top = write(tmp_path, "top.endo", "model top host foraging\noverride param g = 1\noutput speed = g\n")
    assert codes(check_file(top)) == [("E305", "top.endo", 2)]


def test_modules_needing_different_hosts(tmp_path):
    write(tmp_path, "a.endo", "model a host foraging\nparam x = 1\n")
    write(tmp_path, "b.endo", "model b host mapping\nparam y = 1\n")
    top = write(tmp_path, "top.endo", 'model top\nimport "a.endo"\nimport "b.endo"\n')
    assert "E306" in [c for c, _, _ in codes(check_file(top))]


def test_transitions_keep_import_order(tmp_path):
    states = "input at_nest: bool\ninput avoiding: bool\nstates { search: random_walk, rest: idle, retreat: go_home }\ninitial search\n"
    write(tmp_path, "a.endo", "model a host foraging\n" + states + "search -> rest when at_nest\nrest -> search when avoiding\nretreat -> rest when at_nest\n")
    write(tmp_path, "b.endo", "model b host foraging\n" + states + "search -> retreat when avoiding\n")
    top = write(tmp_path, "top.endo", 'model top host foraging\nimport "a.endo"\nimport "b.endo"\n')
    res = check_file(top)
    assert res.ok, codes(res)
    assert [(t.src, t.dst) for t in res.model.transitions] == [
        ("search", "rest"), ("rest", "search"), ("retreat", "rest"), ("search", "retreat")]
