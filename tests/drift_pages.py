"""Reading the published pages for the drift tests: their tables, their prose, their numbers.

A page number is read to the digits it shows ("0.43" is 0.43 ± 0.005), so a recomputed value
matches it when it rounds to it. Every failure message names the page, the table (its heading)
or line, the row and the column, what the page says and what the data give.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

SUPERSCRIPT = str.maketrans("⁰¹²³⁴⁵⁶⁷⁸⁹⁻", "0123456789-")
_SUP = "[⁻⁰¹²³⁴⁵⁶⁷⁸⁹]+"
#: a number as the pages write it: 8·10⁻¹², 10⁶, 2,850, 0.0066, +25.6, -3, 0.3.0, nan
NUMBER = re.compile(
    rf"(?<![\w.])(?:[+−-]?(?:10{_SUP}|[0-9]{{1,3}}(?:,[0-9]{{3}})+(?:\.[0-9]+)?"
    rf"|[0-9]+(?:\.[0-9]+)*(?:·10{_SUP})?)|nan)(?![\w])"
)


# -- numbers ---------------------------------------------------------------------------------------


def number(text: str) -> tuple[float, float]:
    """A page number and half a unit of its last significant digit: ``203`` → (203, 0.5),
    ``8·10⁻¹²`` → (8e-12, 5e-13), ``10⁶`` → (1e6, 5e5), ``0.009`` → (0.009, 0.0005), ``nan`` →
    (nan, 0). A number with a thousands comma is written to its significant digits, its
    trailing zeros not among them: ``2,850`` → (2850, 5), ``8,000`` → (8000, 500)."""
    t = text.strip().replace("−", "-")
    if t == "nan":
        return math.nan, 0.0
    if m := re.fullmatch(rf"([+-]?)10({_SUP})", t):
        exp = int(m.group(2).translate(SUPERSCRIPT))
        return float(f"{m.group(1)}1e{exp}"), 0.5 * 10.0**exp
    if m := re.fullmatch(r"([+-]?[0-9]{1,3}(?:,[0-9]{3})+)", t):
        digits = m.group(1).replace(",", "")
        zeros = len(digits) - len(digits.rstrip("0"))
        return float(digits), 0.5 * 10.0**zeros
    t = t.replace(",", "").translate(SUPERSCRIPT)
    m = re.fullmatch(r"([+-]?[0-9]+(?:\.([0-9]+))?)(?:·10(-?[0-9]+))?", t)
    if not m:
        raise ValueError(f"not a number: {text!r}")
    exp = int(m.group(3) or 0)
    decimals = len(m.group(2) or "")
    return float(m.group(1)) * 10.0**exp, 0.5 * 10.0 ** (exp - decimals)


def two_digits(text: str) -> tuple[float, float]:
    """A p value printed with two significant digits (Python's ``.2g``: ``0.4`` is 0.40, ``1``
    is 1.0): the value and half a unit of its second significant digit."""
    value, _ = number(text)
    if not math.isfinite(value) or value == 0:
        return value, 0.0
    return value, 0.5 * 10.0 ** (math.floor(math.log10(abs(value))) - 1)


def numbers_in(text: str) -> list[str]:
    """The numbers of a cell or a quote, in order, as written."""
    return [m.group() for m in NUMBER.finditer(text)]


def agrees(shown: tuple[float, float], value: float) -> bool:
    """Whether ``value`` rounds to the page's number (``shown``: value and half a unit)."""
    (page, tol), value = shown, float(value)
    if math.isnan(page) or math.isnan(value):
        return math.isnan(page) and math.isnan(value)
    return math.isclose(page, value, abs_tol=tol * 1.0001)


def cell_agrees(text: str, values: list[float], p_values: bool = False) -> bool:
    """Whether the numbers of a cell, in order, are ``values`` to the digits shown (``p_values``:
    printed with two significant digits, see :func:`two_digits`)."""
    shown = [(two_digits if p_values else number)(t) for t in numbers_in(text)]
    return len(shown) == len(values) and all(map(agrees, shown, values))


def fmt(values: list[float]) -> str:
    """Recomputed values for a message, with digits to spare."""
    return ", ".join(f"{v:.4g}" for v in values)


def plain(cell: str) -> str:
    """A cell without its bold marks."""
    return cell.replace("**", "").strip()


# -- tables ----------------------------------------------------------------------------------------


@dataclass
class Table:
    """A markdown table: the heading it stands under, its header cells, its rows (by header
    cell) and the line of each row."""

    heading: str
    header: list[str]
    rows: list[dict[str, str]]
    lines: list[int]


def _cells(line: str) -> list[str]:
    return [c.strip() for c in re.split(r"(?<!\\)\|", line.strip().strip("|"))]


def tables(markdown: str) -> list[Table]:
    """Every table of a page outside code blocks, in page order."""
    out, heading, fenced, current = [], "", False, None
    for n, line in enumerate(markdown.splitlines(), 1):
        if line.startswith("```"):
            fenced = not fenced
        if fenced or not line.startswith("|"):
            current = None
            if not fenced and line.startswith("#"):
                heading = line.strip()
            continue
        if current is None:
            current = Table(heading, _cells(line), [], [])
            out.append(current)
        elif not re.fullmatch(r"\|[-| :]+\|?", line.strip()):
            current.rows.append(dict(zip(current.header, _cells(line), strict=True)))
            current.lines.append(n)
    return out


def find_table(markdown: str, heading: str, first: str, column: str | None = None) -> Table:
    """The one table under ``heading`` whose first header cell is ``first`` (and, given, which
    has a column ``column``)."""
    found = [
        t
        for t in tables(markdown)
        if t.heading == heading and t.header[0] == first and (column is None or column in t.header)
    ]
    if len(found) != 1:
        raise AssertionError(
            f"{len(found)} tables under {heading!r} start with {first!r} (column {column!r})"
        )
    return found[0]


def missing_rows(where: str, have: list[str], want: list[str]) -> list[str]:
    """A message per row the page must have and does not."""
    return [f"{where}: the row {name!r} is missing" for name in want if name not in have]


# -- prose -----------------------------------------------------------------------------------------


@dataclass
class Block:
    """A paragraph, list item, heading or table row, whitespace-normalised, with its first line
    and, for a table row, its table's (heading, first header cell)."""

    line: int
    text: str
    table: tuple[str, str] | None = None


def blocks(markdown: str) -> list[Block]:
    """A page's text outside code blocks, cut into paragraphs, list items, headings and table
    rows (a table's separator row left out)."""
    out: list[Block] = []
    heading, fenced, header, open_block = "", False, None, False
    for n, line in enumerate(markdown.splitlines(), 1):
        s = line.strip()
        if s.startswith("```"):
            fenced, open_block = not fenced, False
            continue
        if fenced or not s:
            open_block, header = False, None
            continue
        if s.startswith("|"):
            header = header or _cells(s)[0]
            if not re.fullmatch(r"\|[-| :]+\|?", s):
                out.append(Block(n, s, (heading, header)))
            open_block = False
            continue
        header = None
        starts = s.startswith("#") or re.match(r"([-*]|[0-9]+\.) ", s)
        if s.startswith("#"):
            heading = s
        if open_block and not starts:
            out[-1].text += " " + s
        else:
            out.append(Block(n, s))
        open_block = not s.startswith("#")
    for b in out:
        b.text = " ".join(b.text.split())
    return out


#: what looks like a number and is a name: an ordered list's marker, inline code, a link's
#: target, an algorithm's name with its λ, a section, equation, figure, table or theorem
NAMES = re.compile(
    r"^[0-9]+\. |`[^`]*`|\]\([^)]*\)|\b(?:TD|Sarsa|TD-conj|Sarsa-conj)\([0-9.]+\)"
    r"|SPEC §[0-9]+|§[0-9]+|\b(?:eq|Fig)\. [0-9]+(?:[–/][0-9]+)*|\b(?:Table|Theorem) [0-9]+"
)


def prose_numbers(text: str) -> list[tuple[int, int, str]]:
    """(start, end, number) of each number of a block that is not part of a name."""
    names = [m.span() for m in NAMES.finditer(text)]
    return [
        (m.start(), m.end(), m.group())
        for m in NUMBER.finditer(text)
        if not any(a <= m.start() < b for a, b in names)
    ]


def spans(text: str, quote: str) -> list[tuple[int, int]]:
    """Where ``quote`` (whitespace-normalised) stands in ``text``."""
    q = " ".join(quote.split())
    return [(m.start(), m.start() + len(q)) for m in re.finditer(re.escape(q), text)]
