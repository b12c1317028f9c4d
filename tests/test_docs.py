# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The documentation holds together.

A short README with a working table of contents, relative links in README.md and docs/ that lead to
existing files (and headings), and no project file that cites tracker numbers or paths outside the
repository.
"""
from __future__ import annotations

import re
import subprocess
from pathlib import Path
from typing import Dict, List, Set, Tuple

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
README_MAX_BYTES = 14 * 1024  # a guide, not the results (those are in docs/)

# Written so that this file does not match them itself.
FORBIDDEN = {
    "a tracker issue number": re.compile(r"\bissues?[ \-]?#?[0-9]", re.IGNORECASE),
    "an acceptance-criterion number": re.compile(r"\bacceptance [0-9]", re.IGNORECASE),
    "a note outside the repository": re.compile(r"ROS2_ON_PI[P]", re.IGNORECASE),
    "a folder outside the repository (shared)": re.compile(r"\bshared[/]", re.IGNORECASE),
    "a path outside the repository (/work)": re.compile(r"/work[/]", re.IGNORECASE),
}

_FENCE = re.compile(r"^(```|~~~).*?^\1[^\n]*$", re.MULTILINE | re.DOTALL)
_CODE_SPAN = re.compile(r"`[^`\n]*`")
_LINK = re.compile(r"(?<!!)\[([^\]]*)\]\(([^)\s]+)\)|!\[[^\]]*\]\(([^)\s]+)\)")
_HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$", re.MULTILINE)


def _prose(text: str) -> str:
    """Markdown without fenced code blocks and code spans (links there are not links)."""
    return _CODE_SPAN.sub("", _FENCE.sub("", text))


def _slug(heading: str) -> str:
    """The GitHub anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading).replace("`", "")
    return re.sub(r"[^\w\- ]", "", text.strip().lower()).replace(" ", "-")


def _anchors(path: Path) -> Set[str]:
    """Every heading anchor of a Markdown file, with GitHub's -1, -2 ... for repeated headings."""
    seen: Dict[str, int] = {}
    out: Set[str] = set()
    for match in _HEADING.finditer(_FENCE.sub("", path.read_text(encoding="utf-8"))):
        slug = _slug(match.group(2))
        n = seen.get(slug, 0)
        seen[slug] = n + 1
        out.add(slug if n == 0 else f"{slug}-{n}")
    return out


def _links(path: Path) -> List[str]:
    """Targets of the Markdown links and images of a file."""
    return [m.group(2) or m.group(3)
            for m in _LINK.finditer(_prose(path.read_text(encoding="utf-8")))]


def _doc_files() -> List[Path]:
    return [README] + sorted((ROOT / "docs").rglob("*.md"))


def _broken_links(path: Path) -> List[str]:
    """The relative links of ``path`` whose file (or heading, for Markdown) does not exist."""
    broken = []
    for target in _links(path):
        if re.match(r"^[a-z][a-z0-9+.\-]*:", target, re.IGNORECASE):  # http:, https:, mailto:
            continue
        file_part, _, fragment = target.partition("#")
        dest = (path.parent / file_part).resolve() if file_part else path
        if not dest.exists():
            broken.append(f"{target} (no file {dest})")
        elif fragment and dest.suffix == ".md" and fragment not in _anchors(dest):
            broken.append(f"{target} (no heading #{fragment} in {dest.name})")
    return broken


def _section(text: str, title: str) -> str:
    match = re.search(rf"^##\s+{title}\s*$(.*?)(?=^##\s|\Z)", text,
                      re.MULTILINE | re.DOTALL | re.IGNORECASE)
    return match.group(1) if match else ""


def test_readme_is_short():
    size = README.stat().st_size
    assert size <= README_MAX_BYTES, f"README.md is {size} bytes; expected <= {README_MAX_BYTES}"


def test_readme_table_of_contents_links_resolve_to_headings():
    text = README.read_text(encoding="utf-8")
    toc = _section(text, "(?:Table of )?contents")
    assert toc, "README.md has no '## Contents' section"
    targets = [m.group(2) for m in _LINK.finditer(toc) if m.group(2)]
    assert len(targets) >= 3, (f"the table of contents lists {len(targets)} links; expected a "
                               "list of sections")
    anchors = _anchors(README)
    missing = [t for t in targets if not t.startswith("#") or t[1:] not in anchors]
    assert not missing, (f"table-of-contents links without a heading: {missing}; headings: "
                         f"{sorted(anchors)}")
    # Every second-level section after the contents is listed in it.
    sections = [_slug(m.group(2)) for m in _HEADING.finditer(_FENCE.sub("", text))
                if len(m.group(1)) == 2]
    listed = {t[1:] for t in targets}
    unlisted = [s for s in sections if s not in listed
                and s not in ("contents", "table-of-contents")]
    assert not unlisted, f"README sections missing from the table of contents: {unlisted}"


@pytest.mark.parametrize("path", _doc_files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(path):
    broken = _broken_links(path)
    assert not broken, f"{path.relative_to(ROOT)}: broken links: {broken}"


def test_link_checker_sees_a_broken_link(tmp_path):
    (tmp_path / "there.md").write_text("# Here it is\n", encoding="utf-8")
    page = tmp_path / "page.md"
    page.write_text("[a](there.md) [b](there.md#here-it-is) [c](missing.md) [d](there.md#nowhere)\n"
                    "`[e](inside-code.md)` [f](https://example.org/x)\n", encoding="utf-8")
    broken = _broken_links(page)
    assert [b.split(" ")[0] for b in broken] == ["missing.md", "there.md#nowhere"]


def _tracked_text_files() -> List[Tuple[str, str]]:
    try:
        listing = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True,
                                 check=True)
    except (OSError, subprocess.CalledProcessError) as exc:
        pytest.skip(f"not a git checkout ({exc})")
    files = []
    for name in listing.stdout.decode().split("\0"):
        path = ROOT / name
        if not name or not path.is_file():
            continue
        data = path.read_bytes()
        if b"\0" in data:  # binary (PNG figures)
            continue
        files.append((name, data.decode("utf-8", errors="replace")))
    return files


def test_no_project_file_cites_tracker_numbers_or_outside_paths():
    files = _tracked_text_files()
    assert any(name == "README.md" for name, _ in files)
    hits = []
    for name, text in files:
        for what, pattern in FORBIDDEN.items():
            for match in pattern.finditer(text):
                line = text.count("\n", 0, match.start()) + 1
                hits.append(f"{name}:{line}: {what}: {match.group(0)!r}")
    assert not hits, "project files refer to outside references:\n" + "\n".join(hits)


@pytest.mark.parametrize("text, what", [
    ("see issue" " 8 for details", "a tracker issue number"),
    ("(Issue" "-5)", "a tracker issue number"),
    ("acceptance" " 3 holds", "an acceptance-criterion number"),
    ("read /work" "/main/x", "a path outside the repository (/work)"),
    ("shared" "/notes.md", "a folder outside the repository (shared)"),
])
def test_forbidden_patterns_catch_references(text, what):
    assert FORBIDDEN[what].search(text)


def test_forbidden_patterns_leave_ordinary_words():
    text = "forecast issues of the day; rows 1-5; shared memory; the working tree; tissue 3"
    assert not [w for w, p in FORBIDDEN.items() if p.search(text)]
