"""Regenerate docs/models.md and the pictures in docs/models/ from the models themselves.

    python docs/make_gallery.py
"""
from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import endocrine  # noqa: E402
from endocrine.lang.analysis import param_values  # noqa: E402
from endocrine.lang.drawing import draw  # noqa: E402

# model -> (scenario it is run in, the thesis section)
RUNS = {
    "ch3/fixed_d": ("ch3/corridor", "Eq. 3.1, the D sweep"),
    "ch3/system1": ("ch3/obstacles", "System 1, Eq. 3.2"),
    "ch3/system2": ("ch3/office", "System 2, Eq. 3.3"),
    "ch3/random_baseline": ("ch3/maze", "the random baseline"),
    "ch4/sleep": ("ch4/octagon", "Experiment 4.1"),
    "ch4/timer": ("ch4/octagon", "the timer baseline"),
    "ch5/hibas": ("ch5/two_area", "Experiment 5.1"),
    "ch5/random_baseline": ("ch5/two_area", "the random baseline"),
    "ch6/speed": ("ch6/square", "Environment 6.1"),
    "ch6/static_speed": ("ch6/square", "the static baseline"),
    "ch6/adaptive_speed": ("ch6/square", "the engineered baseline"),
    "ch6/sleep": ("ch6/square", "Eq. 6.8, 6.9"),
    "ch6/speed_sleep": ("ch6/funnels", "speed + sleep"),
    "ch6/pref_sleep": ("ch6/two_terrain", "preference + sleep"),
    "ch6/pref_speed": ("ch6/two_terrain", "preference + speed"),
    "ch6/amalgamation": ("ch6/two_terrain", "preference + sleep + speed"),
}
CHAPTERS = {"ch3": "Chapter 3: hormones steer the motors (dispersion for mapping)",
            "ch4": "Chapter 4: hormones arbitrate sleep in foraging",
            "ch5": "Chapter 5: HIBAS, behaviour arbitration for a heterogeneous swarm",
            "ch6": "Chapter 6: speed regulation, the new sleep hormone and the amalgamation"}


def decisions(text: str) -> list[str]:
    out = []
    lines = text.splitlines()
    for i, line in enumerate(lines):
        if "Decision" in line and line.lstrip().startswith("#"):
            chunk = [line.strip().lstrip("#").strip()]
            for nxt in lines[i + 1:]:
                if nxt.lstrip().startswith("#") and "Decision" not in nxt:
                    chunk.append(nxt.strip().lstrip("#").strip())
                else:
                    break
            out.append(" ".join(chunk))
    return out


def main():
    models = sorted((ROOT / "models").glob("ch*/*.endo"))
    doc = ["# The models", "",
           "Every system of the thesis, and every system it was compared against, written once in the",
           "language (`models/<chapter>/`), with the scenarios beside them. Combinations import the",
           "single systems rather than copying them. Regenerate this page with",
           "`python docs/make_gallery.py`. Parameters can be changed with `--param NAME=VALUE` or",
           "`--params-file`; every Decision below is a parameter, a separate variant or a scenario",
           "key.", ""]
    chapter = None
    for path in models:
        rel = path.relative_to(ROOT / "models").with_suffix("")
        key = str(rel)
        ch = key.split("/")[0]
        if ch != chapter:
            chapter = ch
            doc += [f"## {CHAPTERS[ch]}", ""]
        res = endocrine.check_file(path.relative_to(ROOT))
        m = res.model
        pic = f"models/{key.replace('/', '_')}.png"
        draw(res.graph, ROOT / "docs" / pic, "png", title=f"{m.name}", dpi=70, model=res.model, sources=res.sources)
        scenario, where = RUNS.get(key, (None, ""))
        doc += [f"### `{key}.endo`: {m.name}", "", f"{m.doc}" + (f" ({where})" if where else ""), ""]
        imports = [f for f in m.files[1:]]
        if imports:
            doc += ["Built from: " + ", ".join(f"`{Path(f).relative_to(ROOT) if Path(f).is_absolute() else f}`" for f in imports), ""]
        doc += [f"![{m.name}]({pic})", ""]
        values = param_values(m)
        own = [p for p in m.params if p.span.file == m.files[0]]
        if m.params:
            doc += ["| parameter | default | meaning |", "|---|---:|---|"]
            for p in m.params:
                mark = "" if p in own else " (imported)"
                doc.append(f"| `{p.name}` | {values[p.name]:g} | {(p.doc or '').replace('|', '/')}{mark} |")
            doc.append("")
        ds = [d for f in m.files for d in decisions(Path(f).read_text())]
        if ds:
            doc += ["Decisions:", ""] + [f"- {d}" for d in dict.fromkeys(ds)] + [""]
        if m.states:
            doc += ["States: " + ", ".join(f"`{s.name}` ({s.behaviour})" for s in m.states) +
                    f"; initial `{m.initial}`.", ""]
        if scenario:
            doc += ["```", f"endocrine run models/{key}.endo --scenario {scenario} --trials 10 --workers 2", "```", ""]
    (ROOT / "docs" / "models.md").write_text("\n".join(doc))
    print(f"wrote docs/models.md ({len(models)} models)")


if __name__ == "__main__":
    main()
