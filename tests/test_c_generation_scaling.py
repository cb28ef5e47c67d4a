"""C generation stays linear in the model (issue 22 item 3): the header is generated from one
lowering of the model plus one for its constants, however many hormones and initial values it
has (one lowering per initial value made `compile --target c` of 3,000 hormones quadratic;
benchmarks/check_scaling.py --c-generation measures the seconds)."""
from __future__ import annotations

from endocrine.backend import c as C
from endocrine.backend import lowering
from endocrine.lang.frontend import check_text

HDR = "model big host foraging\ninput avoiding: bool\n"


def _model(n: int):
    text = HDR + "param base = 2\n" + "".join(
        f"hormone h{i} in 0..250 {{ init base + {i % 7} decay 0.99 stimulus 0.5 * avoiding }}\n" for i in range(n))
    res = check_text(text)
    assert not res.errors, res.errors[:3]
    return res.model


def _lowerings(monkeypatch, m) -> tuple[int, str]:
    made = []
    real = lowering.Lowering.__init__

    def counting(self, *a, **k):
        made.append(1)
        real(self, *a, **k)
    monkeypatch.setattr(lowering.Lowering, "__init__", counting)
    header, _ = C.generate_c(m)
    return len(made), header


def test_lowerings_do_not_grow_with_the_model(monkeypatch):
    small, h_small = _lowerings(monkeypatch, _model(5))
    big, h_big = _lowerings(monkeypatch, _model(60))
    assert small == big <= 2
    # every initial value is still written, with the parameter as a symbol
    assert "s->h59 = p->base + 3.0;" in h_big and "s->h0 = p->base + 0.0;" in h_big
