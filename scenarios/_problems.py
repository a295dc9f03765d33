"""Problems found in an input file, and the one error that lists all of them.

Every rule a file breaks becomes a :class:`Problem`; the reader collects them and raises a single
:class:`InputFileError` whose message has one line per problem, ``file: key.path: value: rule``.
The CLI turns an :class:`InvalidInputError` into exit code 2 and prints only its message.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

MISSING = "(missing)"
"""The ``value`` field of a problem about a key that is not there."""


@dataclass(frozen=True)
class Problem:
    """One broken rule: the key path (``units[1].axles[0].tyres``), the value as written, the rule."""

    key: str
    value: str
    rule: str


class InvalidInputError(ValueError):
    """Input a user can fix (a file, an argument); the CLI prints the message and exits 2."""


class InputFileError(InvalidInputError):
    """A file that broke one or more rules; ``problems`` lists every one of them."""

    def __init__(self, source: str, problems: Sequence[Problem]):
        if not problems:
            raise ValueError("an InputFileError needs at least one problem")
        self.source = source
        self.problems = tuple(problems)
        super().__init__("\n".join(self.lines()))

    def lines(self) -> list[str]:
        """The problems as ``file: key.path: value: rule``, in the order they were found."""
        return [f"{self.source}: {p.key}: {p.value}: {p.rule}" for p in self.problems]


_TOML_TYPE_NAMES = {
    bool: "a boolean",
    int: "an integer",
    float: "a float",
    str: "a string",
    list: "an array",
    dict: "a table",
}


def toml_type_name(value: Any) -> str:
    """'a string', 'an integer', ... : the TOML name of a parsed value's type, for messages."""
    for python_type, name in _TOML_TYPE_NAMES.items():
        if type(value) is python_type:
            return name
    return f"a {type(value).__name__}"


def format_value(value: Any, *, limit: int = 60) -> str:
    """A parsed TOML value written back as TOML (shortened past ``limit`` characters)."""
    text = _as_toml(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


_TOML_ESCAPES = {"\\": "\\\\", '"': '\\"', "\t": "\\t", "\n": "\\n", "\r": "\\r"}
"""How a TOML basic string writes these characters; other unprintable ones become \\uXXXX."""


def _escaped(character: str) -> str:
    if character in _TOML_ESCAPES:
        return _TOML_ESCAPES[character]
    return character if character.isprintable() else f"\\u{ord(character):04X}"


def _as_toml(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return '"' + "".join(_escaped(c) for c in value) + '"'
    if isinstance(value, Mapping):
        return "{ " + ", ".join(f"{k} = {_as_toml(v)}" for k, v in value.items()) + " }"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_as_toml(v) for v in value) + "]"
    return str(value)
