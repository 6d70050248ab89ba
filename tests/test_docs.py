"""The README and docs/: links that resolve, a short front page, no hand-dated figures.

Plain Markdown with relative links, checked here instead of by a site generator: every relative
link in README.md and docs/*.md names an existing file, and a ``#anchor`` names a heading of the
file it points at under GitHub's slug rules; the README stays a front page (at most 320 lines,
``make demo`` and ``make test`` before any other command); no page carries a date or a
"this session" / "this run" / "one run:" figure (figures come from bench/ scripts).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
README = REPO / "README.md"
PAGES = [README, *sorted((REPO / "docs").glob("*.md"))]
MAX_README_LINES = 320

#: [text](target) outside code; images too (the leading ! does not matter)
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
FENCE = re.compile(r"^\s*(```|~~~)")
INLINE_CODE = re.compile(r"`[^`]*`")
DATE = re.compile(r"\b20\d\d-\d\d-\d\d\b")
PHRASES = re.compile(r"\bthis session\b|\bthis run\b|\bone run:", re.IGNORECASE)


def prose_lines(text: str) -> list[tuple[int, str]]:
    """(line number, line) outside fenced code blocks."""
    out, fenced = [], False
    for n, line in enumerate(text.splitlines(), 1):
        if FENCE.match(line):
            fenced = not fenced
            continue
        if not fenced:
            out.append((n, line))
    return out


def github_slug(heading: str) -> str:
    """The anchor GitHub gives a heading: lower case, punctuation but ``-`` and ``_`` dropped,
    each space a ``-`` (markup such as backticks is dropped first, the text inside kept)."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # a link's text
    text = text.replace("`", "").strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)  # \w keeps letters, digits and _ (unicode too)
    return text.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    """Every heading anchor of a Markdown file, with GitHub's -1, -2 ... for repeats."""
    seen: dict[str, int] = {}
    out = set()
    for _, line in prose_lines(path.read_text(encoding="utf-8")):
        m = re.match(r"^(#{1,6})\s+(.*?)\s*#*\s*$", line)
        if not m:
            continue
        slug = github_slug(m.group(2))
        n = seen.get(slug, 0)
        out.add(slug if n == 0 else f"{slug}-{n}")
        seen[slug] = n + 1
    return out


def links(path: Path) -> list[tuple[int, str]]:
    """(line number, target) of every link in the prose of a page (not in code)."""
    out = []
    for n, line in prose_lines(path.read_text(encoding="utf-8")):
        for target in LINK.findall(INLINE_CODE.sub("", line)):
            out.append((n, target))
    return out


def broken_links(path: Path, root: Path = REPO) -> list[str]:
    """What is wrong with each relative link of a page (empty when every one resolves); paths in
    the messages are relative to ``root``."""
    problems = []
    for n, target in links(path):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.IGNORECASE):  # http:, https:, mailto: ...
            continue
        file_part, _, anchor = target.partition("#")
        dest = (path.parent / file_part).resolve() if file_part else path
        where = f"{path.relative_to(root)}:{n}: {target}"
        if not dest.exists():
            problems.append(f"{where}: no file {dest.relative_to(root) if dest.is_relative_to(root) else dest}")
        elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            problems.append(f"{where}: no heading with the anchor #{anchor} in {dest.name}")
    return problems


def test_the_docs_folder_has_an_index_listing_every_page():
    index = REPO / "docs" / "index.md"
    listed = {Path(t.partition("#")[0]).name for _, t in links(index)}
    missing = [p.name for p in PAGES[1:] if p.name != "index.md" and p.name not in listed]
    assert not missing, f"docs/index.md does not list {missing}"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(REPO)))
def test_every_relative_link_resolves(page):
    problems = broken_links(page)
    assert not problems, "\n".join(problems)


def test_a_broken_link_or_anchor_is_reported(tmp_path):
    (tmp_path / "other.md").write_text("# A heading: with `code` and (parens)\n\n## Twice\n## Twice\n")
    page = tmp_path / "page.md"
    page.write_text("[ok](other.md#a-heading-with-code-and-parens) [ok2](other.md#twice-1)\n"
                    "[gone](missing.md) [bad anchor](other.md#nope) [web](https://example.com/x)\n"
                    "```\n[in code](nowhere.md)\n```\n")
    problems = broken_links(page, root=tmp_path)
    assert len(problems) == 2, problems
    assert "missing.md" in problems[0] and "#nope" in problems[1]


@pytest.mark.parametrize("heading, slug", [
    ("The fast mode: million-cell surveys in seconds", "the-fast-mode-million-cell-surveys-in-seconds"),
    ("Figures (`python bench/scale.py`)", "figures-python-benchscalepy"),
    ("Launching from the dock (`--start` outside the survey, `--max-transit`)",
     "launching-from-the-dock---start-outside-the-survey---max-transit"),
    ("The mock ArduSub (`sitl/`)", "the-mock-ardusub-sitl"),
])
def test_github_slugs(heading, slug):
    assert github_slug(heading) == slug


def test_the_readme_is_a_front_page():
    lines = README.read_text(encoding="utf-8").splitlines()
    assert len(lines) <= MAX_README_LINES, f"README.md has {len(lines)} lines (at most {MAX_README_LINES})"


def test_the_readme_tells_make_demo_and_make_test_first():
    text = README.read_text(encoding="utf-8")
    demo, test = text.find("make demo"), text.find("make test")
    assert demo >= 0 and test >= 0, "README.md must say `make demo` and `make test`"
    first_two = max(demo, test)
    # any other command: another make target, the gbnn-mission command, python, pytest, pip, curl
    other = re.compile(r"\bmake (?!demo\b|test\b)[a-z]|\bgbnn-mission [a-z]|\bpython3? |\bpytest\b|\bpip |\bcurl ")
    m = other.search(text)
    assert m is None or m.start() > first_two, (
        f"README.md names {m.group(0)!r} before `make demo` and `make test`")


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(REPO)))
def test_no_hand_dated_figures(page):
    found = []
    for n, line in enumerate(page.read_text(encoding="utf-8").splitlines(), 1):
        if DATE.search(line):
            found.append(f"{n}: date {DATE.search(line).group(0)}")
        found += [f"{n}: {m.group(0)!r}" for m in PHRASES.finditer(line)]
    assert not found, f"{page.relative_to(REPO)}: figures come from bench/ scripts, not dated runs:\n" + "\n".join(found)
