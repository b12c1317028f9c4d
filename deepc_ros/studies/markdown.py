# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Markdown building blocks shared by the report builders.

The study's report (:func:`deepc_ros.studies.study.report`), the Monte-Carlo report
(:func:`deepc_ros.studies.montecarlo_report.report`) and the benchmark's results.md
(``bench/report.py``) are made of the same pieces: headings, paragraphs, images and pipe
tables, each followed by a blank line. Every builder returns a list of lines; a report is
those lists concatenated and joined with newlines (:func:`join`).
"""
from __future__ import annotations

from typing import Any, Iterable, Sequence

__all__ = [
    "md_row", "md_table", "heading", "paragraph", "image", "join",
]


def md_row(cells: Sequence[Any]) -> str:
    """One row of a pipe table.

    Parameters
    ----------
    cells : sequence
        The cells, rendered with ``str`` (an empty string is an empty cell).

    Returns
    -------
    str
        ``| a | b | ... |``.
    """
    return "| " + " | ".join(str(c) for c in cells) + " |"


def md_table(header: Sequence[Any], rows: Iterable[Sequence[Any]]) -> list[str]:
    """A pipe table: header, separator (``|---|`` per column) and rows, no blank line after.

    Parameters
    ----------
    header : sequence
        The column titles; their number sets the separator's.
    rows : iterable of sequence
        The rows, each a sequence of cells (see :func:`md_row`).

    Returns
    -------
    list of str
        The table's lines.

    Raises
    ------
    ValueError
        If ``header`` is empty.
    """
    if len(header) == 0:
        raise ValueError("md_table: the header has no column; expected at least one column title")
    return [md_row(header), "|" + "---|" * len(header)] + [md_row(r) for r in rows]


def heading(text: str, level: int = 2) -> list[str]:
    """A heading and the blank line after it.

    Parameters
    ----------
    text : str
        The title.
    level : int
        1 for ``#``, 2 for ``##``...

    Returns
    -------
    list of str
        ``["## text", ""]``.

    Raises
    ------
    ValueError
        If ``level`` is not between 1 and 6.
    """
    if not 1 <= level <= 6:
        raise ValueError(f"heading level {level!r}: expected 1 to 6")
    return ["#" * level + " " + text, ""]


def paragraph(*texts: str) -> list[str]:
    """Paragraphs, each followed by a blank line.

    Parameters
    ----------
    *texts : str
        One string per paragraph (a line of the file; Markdown wraps it).

    Returns
    -------
    list of str
        ``[text, "", ...]``.
    """
    out: list[str] = []
    for t in texts:
        out += [t, ""]
    return out


def image(alt: str, path: str | None) -> list[str]:
    """An image line and the blank line after it; nothing when there is no file.

    Parameters
    ----------
    alt : str
        The alternative text (caption).
    path : str or None
        The image file, relative to the report; None (a figure not made) gives no lines.

    Returns
    -------
    list of str
        ``["![alt](path)", ""]`` or ``[]``.
    """
    return [] if path is None else [f"![{alt}]({path})", ""]


def join(*blocks: Iterable[str]) -> str:
    """The report: the blocks' lines in order, joined with newlines.

    Parameters
    ----------
    *blocks : iterable of str
        Lists of lines, as the functions of this module return them.

    Returns
    -------
    str
        The Markdown text (no newline added at the end).
    """
    return "\n".join(line for block in blocks for line in block)
