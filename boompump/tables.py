"""Validated access to a parsed TOML table: the input files' (boom file, scenario file) check at the edge.

`Table` wraps one table of a document read with ``tomllib`` together with its dotted path (``links[0]``,
``pump``), so that every failure is a `boompump.errors.InputError` whose one-line message names the field
(``links[0].length_m: must be a positive number, got -9.6``) and says what is allowed. Each accessor
(`Table.number`, `Table.integer`, `Table.string`, `Table.boolean`, `Table.vector`, `Table.table`,
`Table.array`, `Table.raw`) marks its key as used; `Table.done` then rejects any key left unread, so a
misspelt key is an error rather than silently ignored. A ``default`` of ``...`` (the default) makes a key
required.
"""

from __future__ import annotations

import difflib
import math

from boompump.errors import InputError


class Table:
    """A TOML table with its dotted path, so every error names the field.

    ``docs`` is the page that documents the keys; `done` points to it in its unknown-key message, and the
    sub-tables from `table` and `array` inherit it.
    """

    def __init__(self, data: dict, path: str, docs: str | None = None):
        if not isinstance(data, dict):
            raise InputError(f"{path or 'file'}: must be a table")
        self.data = data
        self.path = path
        self.docs = docs
        self.used: set[str] = set()
        self.known: set[str] = set()  # keys asked about (`has`), for the "did you mean" of `done`

    def _name(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def has(self, key: str) -> bool:
        self.known.add(key)
        return key in self.data

    def raw(self, key: str, default=..., kind: str = "a value"):
        self.used.add(key)
        if key not in self.data:
            if default is ...:
                raise InputError(f"{self._name(key)}: missing; {kind} is required")
            return default
        return self.data[key]

    def number(self, key: str, default=..., *, positive=False, nonneg=False, lo=None, hi=None) -> float:
        kind = "a positive number" if positive else "a non-negative number" if nonneg else "a number"
        if lo is not None and hi is not None and not (positive or nonneg):
            kind = f"a number in [{lo}, {hi}]"
        else:
            kind += (f" from {lo:g}" if lo is not None else "") + (f" up to {hi:g}" if hi is not None else "")
        v = self.raw(key, default, kind)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise InputError(f"{self._name(key)}: must be {kind}, got {v!r}")
        v = float(v)
        if not math.isfinite(v):
            raise InputError(f"{self._name(key)}: must be {kind}, got {v}")
        if positive and v <= 0 or nonneg and v < 0 or lo is not None and v < lo or hi is not None and v > hi:
            raise InputError(f"{self._name(key)}: must be {kind}, got {v:g}")
        return v

    def integer(self, key: str, default=..., *, lo: int = 1, hi: int = 10_000) -> int:
        v = self.raw(key, default, f"an integer in [{lo}, {hi}]")
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            raise InputError(f"{self._name(key)}: must be an integer in [{lo}, {hi}], got {v!r}")
        return v

    def string(self, key: str, default=...) -> str:
        v = self.raw(key, default, "a string")
        if not isinstance(v, str):
            raise InputError(f"{self._name(key)}: must be a string, got {v!r}")
        return v

    def choice(self, key: str, options: tuple[str, ...], default=...) -> str:
        v = self.raw(key, default, f"one of {', '.join(options)}")
        if v not in options:
            raise InputError(f"{self._name(key)}: must be one of {', '.join(options)}, got {v!r}")
        return v

    def boolean(self, key: str, default=...) -> bool:
        v = self.raw(key, default, "true or false")
        if not isinstance(v, bool):
            raise InputError(f"{self._name(key)}: must be true or false, got {v!r}")
        return v

    def vector(self, key: str, n: int, default=...) -> tuple[float, ...]:
        v = self.raw(key, default, f"a list of {n} numbers")
        ok = isinstance(v, list) and len(v) == n and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v
        )
        if not ok:
            raise InputError(f"{self._name(key)}: must be a list of {n} finite numbers, got {v!r}")
        return tuple(float(x) for x in v)

    def table(self, key: str, default=...) -> "Table | None":
        v = self.raw(key, default, "a table")
        if v is None:
            return None
        return Table(v, self._name(key), self.docs)

    def array(self, key: str, default=...) -> list["Table"]:
        v = self.raw(key, default, "an array of tables")
        if not isinstance(v, list):
            raise InputError(f"{self._name(key)}: must be an array of tables ([[{key}]])")
        return [Table(item, f"{self._name(key)}[{i}]", self.docs) for i, item in enumerate(v)]

    def done(self) -> None:
        """Reject the first (alphabetically) key that no accessor read, with the nearest known key if one is close
        ("did you mean ...?") and the page that documents the keys."""
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            close = difflib.get_close_matches(unknown[0], sorted(self.used | self.known), n=1)
            mean = f"did you mean {close[0]!r}? " if close else ""
            hint = f" ({mean}see {self.docs})" if self.docs else (f" ({mean.strip()})" if mean else "")
            raise InputError(f"{self._name(unknown[0])}: unknown key{hint}")
