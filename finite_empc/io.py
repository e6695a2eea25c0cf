"""Reading systems from files: CSV or JSON lists of transitions.

A file lists transitions ``state, input, next_state, cost``:

* **CSV**: one transition per line, optional header line
  ``state,input,next_state,cost``, ``#`` starts a comment line.
* **JSON**: a list of ``[state, input, next_state, cost]`` lists or of objects
  with those four keys.

Labels that look like integers become ``int`` (so ``-1`` is the number -1),
other labels stay strings. Costs: integers (``3``) and fractions (``"1/2"``)
are exact; decimals (``0.5``) make the system float unless ``exact=True``,
which reads them as the decimal fraction they spell (``"0.1"`` is 1/10).

Errors name the line (CSV) or item (JSON) and what is wrong, as
:class:`SystemFileError` (a ``ValueError``).
"""

from __future__ import annotations

import csv
import json
import re
from fractions import Fraction
from pathlib import Path

from .system import FiniteSystem

__all__ = ["SystemFileError", "load_system", "parse_label", "parse_cost"]

_INT = re.compile(r"^[+-]?\d+$")
_FRACTION = re.compile(r"^[+-]?\d+\s*/\s*\d+$")
_HEADER = ["state", "input", "next_state", "cost"]


class SystemFileError(ValueError):
    """A transition file that cannot be read; the message names the line or item."""


def parse_label(text):
    """``"-1"`` -> ``-1``; other text stays a (stripped) string; numbers from JSON stay as they are."""
    if isinstance(text, str):
        t = text.strip()
        return int(t) if _INT.match(t) else t
    if isinstance(text, list):
        return tuple(parse_label(t) for t in text)
    return text


def parse_cost(value, exact: bool = False):
    """A cost from a file: int, ``"a/b"`` Fraction, or a decimal (float, or exact decimal fraction)."""
    if isinstance(value, bool):
        raise ValueError(f"cost {value!r} is a bool; expected a number")
    if isinstance(value, int):
        return value
    if isinstance(value, float):
        return Fraction(str(value)) if exact else value
    if not isinstance(value, str):
        raise ValueError(f"cost {value!r} is not a number")
    t = value.strip()
    if _INT.match(t):
        return int(t)
    if _FRACTION.match(t):
        num, den = (int(p) for p in t.split("/"))
        if den == 0:
            raise ValueError(f"cost {t!r} divides by zero")
        return Fraction(num, den)
    try:
        f = float(t)
    except ValueError:
        raise ValueError(f"cost {t!r} is not a number (expected e.g. 3, 1/2 or 0.25)") from None
    if f != f or f in (float("inf"), float("-inf")):
        raise ValueError(f"cost {t!r} is not finite")
    return Fraction(t) if exact else f


def _rows_csv(text: str):
    rows = []
    reader = csv.reader(text.splitlines(keepends=True))
    for row in reader:
        lineno = reader.line_num  # the physical line where the record ends (quoted fields may span lines)
        if not row or not "".join(row).strip() or row[0].lstrip().startswith("#"):
            continue
        if [c.strip().lower() for c in row] == _HEADER:
            continue
        if len(row) != 4:
            raise SystemFileError(f"line {lineno}: expected 4 fields state,input,next_state,cost, got {len(row)}: {row!r}")
        rows.append((f"line {lineno}", row))
    return rows


def _rows_json(text: str):
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise SystemFileError(f"line {err.lineno}: invalid JSON: {err.msg}") from None
    if not isinstance(data, list):
        raise SystemFileError("expected a JSON list of transitions")
    rows = []
    for k, item in enumerate(data):
        where = f"item {k}"
        if isinstance(item, dict):
            missing = [key for key in _HEADER if key not in item]
            if missing:
                raise SystemFileError(f"{where}: missing key(s) {missing}")
            item = [item[key] for key in _HEADER]
        if not isinstance(item, list) or len(item) != 4:
            raise SystemFileError(f"{where}: expected [state, input, next_state, cost], got {item!r}")
        rows.append((where, item))
    return rows


def load_system(path, *, exact: bool | None = None) -> FiniteSystem:
    """Read a :class:`FiniteSystem` from a CSV or JSON file of transitions.

    Parameters
    ----------
    path : str or Path
        ``.json`` files are read as JSON, anything else as CSV.
    exact : bool, optional
        ``True`` reads decimals as exact decimal fractions; ``False`` forces
        float mode; default: exact unless a cost is a decimal.

    Raises
    ------
    SystemFileError
        Naming the line or item: wrong number of fields, a cost that is not a
        number, a repeated (state, input) pair, an empty file.
    OSError
        If the file cannot be read.
    """
    path = Path(path)
    text = path.read_text()
    rows = _rows_json(text) if path.suffix.lower() == ".json" else _rows_csv(text)
    if not rows:
        raise SystemFileError(f"{path}: no transitions found")
    transitions, seen = [], {}
    for where, (x, u, y, c) in rows:
        try:
            cost = parse_cost(c, exact=bool(exact))
        except ValueError as err:
            raise SystemFileError(f"{where}: {err}") from None
        x, u, y = parse_label(x), parse_label(u), parse_label(y)
        for what, label in (("state", x), ("input", u)):
            try:
                hash(label)
            except TypeError:
                raise SystemFileError(f"{where}: the {what} label {label!r} is unhashable (a JSON object?); "
                                      "labels must be numbers, strings or lists of them") from None
        if (x, u) in seen:
            raise SystemFileError(f"{where}: repeats the (state, input) pair {(x, u)!r} of {seen[(x, u)]}")
        seen[(x, u)] = where
        transitions.append((x, u, y, cost))
    try:
        return FiniteSystem.from_transitions(transitions, exact=None if exact is None else exact)
    except (ValueError, TypeError) as err:
        raise SystemFileError(f"{path}: {err}") from None
