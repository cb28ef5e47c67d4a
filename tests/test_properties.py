"""Property tests: mutated and generated inputs give diagnostics, never an exception, quickly."""
import time
from pathlib import Path

from hypothesis import HealthCheck, given, settings, strategies as st

from endocrine import check_text
from conftest import MODELS

SEEDS = [p.read_text() for p in MODELS] + [p.read_text() for p in
                                           sorted(Path("tests/fixtures/check/valid").glob("*.endo"))]
TOKENS = ["model", "host", "foraging", "hormone", "h", "in", "0..1", "{", "}", "(", ")", "[", "]", "decay",
          "0.9", "stimulus", "*", "+", "-", "/", "let", "=", "x", "->", "when", "states", ":", ",", "emit",
          "count", "m", "received", "where", "m.distance", ">", "<", "and", "not", "if", "then", "else",
          "family", "area", "from", "memory", "on", "enter", "import", '"x.endo"', "prev", "argmax", "\n",
          "1e999", "..", ".", "#", "output", "speed", "initial", "override"]


def check_quickly(text: str):
    t0 = time.perf_counter()
    res = check_text(text, "<gen>", base_dir="tests/fixtures/check/valid")
    took = time.perf_counter() - t0
    for d in res.diagnostics:
        assert d.code != "E999", d
        assert d.span is None or d.span.line >= 1
    # a hang guard, not a speed target (benchmarks/check_scaling.py measures the speed)
    assert took < 30.0, f"checking took {took:.2f}s"
    return res


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(SEEDS), st.data())
def test_mutated_models_never_crash(seed, data):
    text = seed
    for _ in range(data.draw(st.integers(1, 4))):
        op = data.draw(st.sampled_from(["delete", "insert", "swap", "truncate"]))
        i = data.draw(st.integers(0, max(0, len(text) - 1)))
        if op == "delete":
            j = data.draw(st.integers(i, min(len(text), i + 20)))
            text = text[:i] + text[j:]
        elif op == "insert":
            text = text[:i] + data.draw(st.sampled_from(TOKENS + ["'", "@", "\x00", "\u00e9"])) + text[i:]
        elif op == "swap":
            words = text.split(" ")
            if len(words) > 2:
                a = data.draw(st.integers(0, len(words) - 1))
                b = data.draw(st.integers(0, len(words) - 1))
                words[a], words[b] = words[b], words[a]
                text = " ".join(words)
        else:
            text = text[:i]
    check_quickly(text)


@settings(max_examples=150, deadline=None)
@given(st.lists(st.sampled_from(TOKENS), max_size=60))
def test_generated_token_soup_never_crashes(tokens):
    check_quickly("model g host foraging\n" + " ".join(tokens))


@settings(max_examples=100, deadline=None)
@given(st.text(max_size=300))
def test_arbitrary_text_never_crashes(text):
    check_quickly(text)
