"""Strict JSON: how every JSON file and ``--json`` output of gljmpa is written.

JSON has no NaN or Infinity (RFC 8259), and Python's :mod:`json` writes them as bare tokens that
a strict parser refuses. Here a non-finite number becomes ``null``, and the object holding it
gets an entry ``"non_finite"`` saying which of its keys were so and what they held (``"NaN"``,
``"Infinity"``, ``"-Infinity"``, or for a list how many entries), so that a reader is told why a
value is missing instead of meeting a bare null. numpy scalars and arrays are written as the
Python numbers and lists they hold; tuples as lists. Nothing else is converted: other types are
a ``TypeError`` (or go through ``default``), as with :func:`json.dumps`.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from collections.abc import Callable
from typing import IO, Any

#: The key of an object's note on the values it held that were not finite numbers.
NON_FINITE = "non_finite"


def _word(number: float) -> str:
    return "NaN" if math.isnan(number) else ("Infinity" if number > 0 else "-Infinity")


class _Converter:
    def __init__(self, default: Callable[[Any], Any] | None):
        self.default = default

    def value(self, value: Any) -> tuple[Any, Counter | None]:
        """``value`` in JSON's types, and what non-finite numbers it held outside any object
        (None: none)."""
        if value is None or isinstance(value, str | bool):
            return value, None
        if isinstance(value, int):
            return int(value), None
        if isinstance(value, float):
            if math.isfinite(value):
                return float(value), None
            return None, Counter([_word(value)])
        if isinstance(value, dict):
            return self.mapping(value), None
        if isinstance(value, list | tuple):
            return self.sequence(value)
        if hasattr(value, "dtype") and hasattr(value, "tolist"):  # numpy array or scalar
            return self.value(value.tolist())
        if self.default is not None:
            return self.value(self.default(value))
        raise TypeError(f"Object of type {type(value).__name__} is not JSON serializable")

    def sequence(self, items) -> tuple[list, Counter | None]:
        out, seen = [], Counter()
        for item in items:
            converted, found = self.value(item)
            out.append(converted)
            if found:
                seen.update(found)
        return out, (seen or None)

    def mapping(self, data: dict) -> dict:
        out, notes = {}, {}
        for key, item in data.items():
            if hasattr(key, "dtype") and hasattr(key, "item"):  # a numpy scalar key
                key = key.item()
            converted, found = self.value(item)
            out[key] = converted
            if found:
                notes[str(key)] = _describe(converted, found)
        if notes:
            if NON_FINITE in out:  # keep an existing entry of that name
                notes = {**dict(out[NON_FINITE] or {}), **notes}
            out[NON_FINITE] = notes
        return out


def _describe(converted: Any, found: Counter) -> str:
    """What a value written as null held: ``"NaN"`` for a number; for a list, e.g.
    ``"3 of 58 entries not finite (2 NaN, 1 Infinity), written as null"``."""
    if not isinstance(converted, list):
        return next(iter(found))
    words = ", ".join(f"{count} {word}" for word, count in sorted(found.items()))
    return (f"{sum(found.values())} of {_leaves(converted)} entries not finite ({words}), "
            "written as null")


def _leaves(items: list) -> int:
    return sum(_leaves(item) if isinstance(item, list) else 1 for item in items)


def strict(data: Any, *, default: Callable[[Any], Any] | None = None) -> Any:
    """``data`` in JSON's types with every non-finite number replaced by None, each object
    that held one noted under :data:`NON_FINITE`."""
    return _Converter(default).value(data)[0]


def dumps(data: Any, *, default: Callable[[Any], Any] | None = None, **kwargs) -> str:
    """Strict JSON text of ``data`` (:func:`strict`, then ``json.dumps(allow_nan=False)``)."""
    return json.dumps(strict(data, default=default), allow_nan=False, **kwargs)


def dump(data: Any, fh: IO[str], *, default: Callable[[Any], Any] | None = None,
         **kwargs) -> None:
    """Strict JSON of ``data`` written to ``fh``."""
    fh.write(dumps(data, default=default, **kwargs))

