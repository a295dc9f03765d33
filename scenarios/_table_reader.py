"""Reading one TOML table against its schema while collecting, not raising, every problem.

A :class:`TableReader` is asked for each valid key in turn (``number``, ``integer``, ``string``,
``boolean``, ``table``, ``tables``); each getter returns the value, or ``None`` after recording a
:class:`~combistab.scenarios._problems.Problem` (missing, wrong type, not finite, out of range).
``finish()`` then reports every key that was never asked for as unknown, listing the valid ones.
Nothing is filled in silently: an optional key that is absent reads as ``None``.
:func:`read_toml_file` turns an unreadable or malformed file into the same kind of problem.
"""

from __future__ import annotations

import math
import sys
import tomllib
import unicodedata
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from ._problems import MISSING, InputFileError, Problem, format_value, toml_type_name

DOCUMENT = "(document)"
"""The key path used for problems with a file as a whole (unreadable, not TOML)."""


MAX_EXACT_INTEGER = 2**53
"""Integers beyond this lose digits as floats (the numbers the models compute with)."""

FREE_TEXT_CONTROLS = "\t\n\r"
"""The control characters a free-text string (a description) may contain."""

BYTE_ORDER_MARK = "\ufeff"
"""What some editors put at the start of a UTF-8 file; TOML does not allow it, so it is dropped
before parsing (the rest of the file is read as written)."""


def read_toml_file(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file (a leading UTF-8 byte-order mark is ignored).

    A file that cannot be read, is not UTF-8 or is not TOML raises :class:`InputFileError` with
    one problem naming the file and the reason.
    """
    source = str(path)
    try:
        with open(path, "rb") as stream:
            data = stream.read()
    except OSError as error:
        reason = error.strerror or str(error)
        raise InputFileError(
            source, [Problem(DOCUMENT, "(unreadable)", f"cannot read the file: {reason}")]
        ) from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise InputFileError(
            source,
            [
                Problem(
                    DOCUMENT,
                    "(not UTF-8)",
                    f"cannot decode the file as UTF-8: {error.reason} at byte {error.start}",
                )
            ],
        ) from None
    return read_toml_text(text, source=source)


def read_toml_text(text: str, *, source: str) -> dict[str, Any]:
    """Parse TOML ``text`` (e.g. a file's text shipped elsewhere; a leading byte-order mark is
    ignored); malformed text raises :class:`InputFileError` naming ``source``."""
    try:
        return tomllib.loads(text.removeprefix(BYTE_ORDER_MARK))
    except tomllib.TOMLDecodeError as error:
        raise InputFileError(source, [Problem(DOCUMENT, "(not TOML)", f"invalid TOML: {error}")]) from None


class TableReader:
    """Reads the keys of ``table`` (found at key path ``path``) into Python values.

    Parameters
    ----------
    table : Mapping
        The parsed TOML table.
    path : str
        Its key path in the file ('' for the document, 'units[1]', 'tyre.friction').
    problems : list of Problem
        Shared list every reader of one file appends to.
    """

    def __init__(self, table: Mapping[str, Any], path: str, problems: list[Problem]):
        self._table = table
        self.path = path
        self._problems = problems
        self._asked: list[str] = []  # the valid keys of this table, as the getters ask for them
        self._forbidden: list[str] = []

    # -- helpers ---------------------------------------------------------------------------
    def key(self, name: str) -> str:
        """The full key path of ``name`` in this table."""
        return f"{self.path}.{name}" if self.path else name

    def report(self, name: str, value: Any, rule: str) -> None:
        """Record a problem with key ``name`` of this table (``value`` as parsed, or MISSING)."""
        shown = value if value is MISSING else format_value(value)
        self._problems.append(Problem(self.key(name), shown, rule))

    def has(self, name: str) -> bool:
        """Whether the table gives ``name`` (does not count as asking for it)."""
        return name in self._table

    def raw(self, name: str) -> Any:
        """The value of ``name`` as parsed, unchecked (None if absent; does not count as asking)."""
        return self._table.get(name)

    def _fetch(self, name: str, optional: bool) -> Any:
        self._asked.append(name)
        if name not in self._table:
            if not optional:
                self.report(name, MISSING, "required key is missing")
            return None
        return self._table[name]

    # -- getters ---------------------------------------------------------------------------
    def number(
        self,
        name: str,
        *,
        optional: bool = False,
        above: float | None = None,
        at_least: float | None = None,
        equal_to: float | None = None,
        why: str = "",
    ) -> float | None:
        """A finite real number (TOML integer or float), optionally bounded.

        ``above`` is an exclusive lower bound, ``at_least`` an inclusive one, ``equal_to`` the
        only valid value; ``why`` is appended to a bound's rule.
        """
        value = self._fetch(name, optional)
        if value is None:
            return None
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.report(name, value, f"must be a number, not {toml_type_name(value)}")
            return None
        try:
            number = float(value)
        except OverflowError:  # an integer beyond the float range
            largest = sys.float_info.max
            self.report(name, value, f"must be at most {largest:.1e} in magnitude (the float range)")
            return None
        if not math.isfinite(number):
            self.report(name, value, "must be finite")
            return None
        suffix = f" ({why})" if why else ""
        if above is not None and not number > above:
            self.report(name, value, f"must be > {above:g}{suffix}")
            return None
        if at_least is not None and not number >= at_least:
            self.report(name, value, f"must be >= {at_least:g}{suffix}")
            return None
        if equal_to is not None and number != equal_to:
            self.report(name, value, f"must be {equal_to!r}{suffix}")
            return None
        return number

    def integer(self, name: str, *, optional: bool = False) -> int | None:
        """A TOML integer (a float such as 8.0 is a wrong type)."""
        value = self._fetch(name, optional)
        if value is None:
            return None
        if isinstance(value, bool) or not isinstance(value, int):
            self.report(name, value, f"must be an integer, not {toml_type_name(value)}")
            return None
        if abs(value) > MAX_EXACT_INTEGER:
            self.report(name, value, f"must be at most {MAX_EXACT_INTEGER} in magnitude (exact as a float)")
            return None
        return value

    def string(
        self,
        name: str,
        *,
        optional: bool = False,
        choices: Iterable[str] | None = None,
        what: str = "value",
        allow_empty: bool = False,
        free_text: bool = False,
    ) -> str | None:
        """A string, non-empty unless ``allow_empty``; with ``choices``, one of them (listed).

        No control characters (NUL, escape, ...: a name ends up in XML models, file and entity
        paths); ``free_text`` allows tab and line breaks.
        """
        value = self._fetch(name, optional)
        if value is None:
            return None
        if not isinstance(value, str):
            self.report(name, value, f"must be a string, not {toml_type_name(value)}")
            return None
        allowed = FREE_TEXT_CONTROLS if free_text else ""
        control = next((c for c in value if unicodedata.category(c) == "Cc" and c not in allowed), None)
        if control is not None:
            where = "only tab and line breaks allowed" if free_text else "none allowed"
            self.report(name, value, f"must not contain control characters ({control!r}; {where})")
            return None
        if choices is not None:
            valid = sorted(choices)
            if value not in valid:
                self.report(name, value, f"unknown {what}; valid: {', '.join(valid)}")
                return None
        elif not allow_empty and not value.strip():
            self.report(name, value, "must not be empty")
            return None
        return value

    def boolean(self, name: str, *, optional: bool = False) -> bool | None:
        """A TOML boolean."""
        value = self._fetch(name, optional)
        if value is None:
            return None
        if not isinstance(value, bool):
            self.report(name, value, f"must be a boolean (true or false), not {toml_type_name(value)}")
            return None
        return value

    def table(self, name: str, *, optional: bool = False) -> TableReader | None:
        """A sub-table, as a reader of its own (sharing this reader's problem list)."""
        value = self._fetch(name, optional)
        if value is None:
            return None
        if not isinstance(value, Mapping):
            self.report(name, value, f"must be a table, not {toml_type_name(value)}")
            return None
        return TableReader(value, self.key(name), self._problems)

    def tables(self, name: str, *, optional: bool = False) -> list[TableReader | None] | None:
        """An array of tables: one reader per element, ``None`` for an element that is not a table."""
        value = self._fetch(name, optional)
        if value is None:
            return None
        if not isinstance(value, list):
            self.report(name, value, f"must be an array of tables, not {toml_type_name(value)}")
            return None
        readers: list[TableReader | None] = []
        for index, element in enumerate(value):
            element_path = f"{self.key(name)}[{index}]"
            if isinstance(element, Mapping):
                readers.append(TableReader(element, element_path, self._problems))
            else:
                self._problems.append(
                    Problem(
                        element_path, format_value(element), f"must be a table, not {toml_type_name(element)}"
                    )
                )
                readers.append(None)
        return readers

    def array(self, name: str, *, optional: bool = False) -> list | None:
        """A TOML array (its elements unchecked: the caller checks and reports them)."""
        value = self._fetch(name, optional)
        if value is None:
            return None
        if not isinstance(value, list):
            self.report(name, value, f"must be an array, not {toml_type_name(value)}")
            return None
        return value

    @property
    def problem_count(self) -> int:
        """How many problems the file has so far (all readers of the file share the list)."""
        return len(self._problems)

    def forbid(self, name: str, rule: str) -> None:
        """Report ``name`` with ``rule`` if the table gives it (a key not valid in this place)."""
        self._forbidden.append(name)
        if name in self._table:
            self.report(name, self._table[name], rule)

    def finish(self) -> None:
        """Report every key of the table that no getter asked for, listing the valid keys."""
        valid = ", ".join(sorted(set(self._asked)))
        for name, value in self._table.items():
            if name not in self._asked and name not in self._forbidden:
                self.report(name, value, f"unknown key; valid keys: {valid}")
