"""Writes docs/fidelity.md from docs/fidelity/_head.md and the chapter sections
docs/fidelity/ch3.md .. ch6.md (each kept beside the script that draws its traces).

    python docs/fidelity/assemble.py          # tests/test_docs.py checks it is up to date
"""
import re
from pathlib import Path

HERE = Path(__file__).resolve().parent
TARGET = HERE.parent / "fidelity.md"


def anchor(title: str) -> str:
    """GitHub's anchor of a heading."""
    return re.sub(r"[^\w\- ]", "", title.strip().lower()).replace(" ", "-")


def demoted(text: str) -> str:
    r"""Every heading one level down, outside code blocks.

    >>> demoted("# A\n```\n# a comment\n```\n## B\n")
    '## A\n```\n# a comment\n```\n### B\n'
    """
    out, fenced = [], False
    for line in text.splitlines(keepends=True):
        if line.startswith("```"):
            fenced = not fenced
        out.append("#" + line if not fenced and re.match(r"#+ ", line) else line)
    return "".join(out)


def assembled() -> str:
    parts = [(HERE / "_head.md").read_text(encoding="utf-8").rstrip() + "\n"]
    chapters = sorted(HERE.glob("ch[0-9].md"))
    titles = []
    for p in chapters:
        first = next((ln for ln in p.read_text(encoding="utf-8").splitlines() if ln.startswith("#")), None)
        if first:
            titles.append(first.lstrip("#").strip())
    parts.append("Contents: " + " · ".join(f"[{t.split(':')[0]}](#{anchor(t)})" for t in titles) + "\n")
    parts.append("<!-- written by docs/fidelity/assemble.py from docs/fidelity/_head.md and ch*.md: edit those -->\n")
    for p in chapters:
        text = p.read_text(encoding="utf-8")
        if text.startswith("# "):             # a chapter's own page: its headings one level down
            text = demoted(text)
        # links are relative to docs/fidelity/ there, to docs/ here
        text = re.sub(r"\]\(\.\./", "](", text)
        text = re.sub(r"\]\((?!https?:|#|/)([^)]+)\)", lambda m: m.group(0) if "/" in m.group(1) or m.group(1).endswith(".md")
                      else f"](fidelity/{m.group(1)})", text)
        parts.append(text.rstrip() + "\n")
    return "\n".join(parts)


if __name__ == "__main__":
    TARGET.write_text(assembled(), encoding="utf-8")
    print("wrote", TARGET)
