"""Small text helpers of the paper report's sections (private; shared by :mod:`.report` and the studies)."""

from __future__ import annotations


def number(v, digits: int = 4) -> str:
    """``v`` with ``digits`` significant digits, ``"-"`` for None (a table cell)."""
    return "-" if v is None else f"{float(v):.{digits}g}"


def spans(values) -> str:
    """Sorted integers as runs: ``(1, 2, 3, 5, 7, 8)`` as ``"1..3, 5, 7, 8"`` (a progress line, a report sentence)."""
    out = []
    for v in sorted(values):
        if out and out[-1][1] == v - 1:
            out[-1][1] = v
        else:
            out.append([v, v])
    return ", ".join(f"{a}..{b}" if b > a + 1 else f"{a}, {b}" if b > a else f"{a}" for a, b in out)
