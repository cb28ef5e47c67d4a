"""One style for every figure: state colours, labels with units, the matplotlib style.

Every picture that shows states (``endocrine graph``, ``run --render``, ``plot-trace``) takes
its colours from :func:`state_colours`, a map from the model's state order (the order of its
``states { ... }`` block) to a fixed palette, so that a state has the same colour in every
panel and every figure of a model.

>>> c = state_colours(["search", "approach", "carry"])
>>> c["search"], c["carry"]
('#0072b2', '#009e73')
>>> state_colours(["search", "approach", "carry"]) == c     # deterministic
True
>>> axis_label("speed", "cm/s"), axis_label("energy efficiency", None)
('speed (cm/s)', 'energy efficiency')
"""
from __future__ import annotations

from pathlib import Path
from typing import Iterable

#: colour-blind-safe colours first (Okabe & Ito 2008, ordered so that neighbours differ most), then
#: tab20's; state k of a model gets PALETTE[k % len(PALETTE)]. The sixth is tab10's brown, not
#: Okabe & Ito's sky blue (ninth now): a sixth state in sky blue was hard to tell from the first's
#: blue (Chapter 6's `rest` and `outbound`); tests/test_figures.py checks the first six apart.
PALETTE = ("#0072b2", "#e69f00", "#009e73", "#cc79a7", "#d55e00", "#8c564b", "#f0e442", "#000000",
           "#56b4e9", "#7f7f7f", "#17becf", "#bcbd22", "#9467bd", "#aec7e8", "#ffbb78", "#98df8a",
           "#ff9896", "#c5b0d5", "#c49c94", "#f7b6d2")

#: the colour of a state a figure meets that the model does not declare (a trace of another model)
UNKNOWN_STATE = "#bdbdbd"

#: seconds per simulator tick, the one declaration of it (the engine's ``sim.engine.data.TICK_S`` is
#: this value: the simulator may import this base module, never the other way)
SIM_TICK_S = 0.1


def state_colours(states: Iterable[str]) -> dict[str, str]:
    """{state: colour} from the model's state order (deterministic; the same in every figure)."""
    return {s: PALETTE[k % len(PALETTE)] for k, s in enumerate(dict.fromkeys(states))}


def colour_of(colours: dict[str, str], state: str) -> str:
    return colours.get(state, UNKNOWN_STATE)


def axis_label(name: str, unit: str | None) -> str:
    """``name (unit)``; a unit of ``-`` or none leaves the name alone."""
    return f"{name} ({unit})" if unit and unit != "-" else name


def value_unit(profile, name: str) -> str | None:
    """The unit a host profile declares for an input or output (``None`` when it declares none)."""
    if profile is None:
        return None
    spec = profile.inputs.get(name) or profile.outputs.get(name)
    return spec.unit if spec is not None else None


class StyleError(ValueError):
    pass


def check_style(style: str | None) -> str | None:
    """A matplotlib style name (``matplotlib.style.available``) or a ``.mplstyle`` file; StyleError
    (listing the names) otherwise."""
    if not style:
        return None
    import matplotlib.style as mstyle
    if style in mstyle.available or style == "default":
        return style
    p = Path(style)
    if p.suffix == ".mplstyle" or p.exists():
        if not p.is_file():
            raise StyleError(f"--style {style}: no such style file")
        try:
            import matplotlib
            matplotlib.rc_params_from_file(str(p), use_default_template=False)
        except (OSError, UnicodeDecodeError, ValueError) as e:
            raise StyleError(f"--style {style}: not a matplotlib style file ({e})") from None
        return str(p)
    raise StyleError(f"--style '{style}' is neither a matplotlib style nor a file; the styles are: "
                     + ", ".join(sorted(mstyle.available)))


def pyplot():
    """matplotlib.pyplot on the Agg backend (no display needed)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def style_context(style: str | None):
    """A context manager applying the house defaults, then ``style`` (validated) on top."""
    import matplotlib.pyplot as plt
    rc = {"axes.spines.top": False, "axes.spines.right": False, "legend.frameon": False,
          "savefig.bbox": "tight", "figure.dpi": 100, "axes.titlesize": 10, "axes.labelsize": 9,
          "xtick.labelsize": 8, "ytick.labelsize": 8, "legend.fontsize": 8}
    styles = [rc] + ([check_style(style)] if style else [])
    return plt.style.context(styles)


def finish(ax, title: str | None = None, xlabel: str | None = None, ylabel: str | None = None) -> None:
    """Apply ``--title`` / ``--xlabel`` / ``--ylabel`` where given (they win over the defaults)."""
    if title is not None:
        ax.set_title(title)
    if xlabel is not None:
        ax.set_xlabel(xlabel)
    if ylabel is not None:
        ax.set_ylabel(ylabel)
