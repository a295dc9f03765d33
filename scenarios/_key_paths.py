"""Key paths into a parsed TOML document: ``units[3].cm_x_m`` names one value of a vehicle file.

Used to vary any numeric key of a vehicle file (a loading sweep) without editing the file: the
value is set in the parsed document, which is then validated as a whole like the file itself.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Mapping
from typing import Any

from ._problems import InvalidInputError

_TOKEN = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)")


def parse_key_path(path: str) -> list[str | int]:
    """``"units[3].cm_x_m"`` -> ``["units", 3, "cm_x_m"]``; a malformed path raises."""
    parts: list[str | int] = []
    for piece in path.split("."):
        match = _TOKEN.fullmatch(piece)
        if not match:
            raise InvalidInputError(f"{path}: not a key path (expected e.g. units[3].cm_x_m)")
        parts.append(match.group(1))
        parts.extend(int(i) for i in re.findall(r"\[(\d+)\]", match.group(2)))
    return parts


def with_value(document: Mapping[str, Any], path: str, value: Any, *, source: str) -> dict[str, Any]:
    """A copy of ``document`` with the existing numeric key at ``path`` set to ``value``."""
    result = copy.deepcopy(dict(document))
    parts = parse_key_path(path)
    node: Any = result
    for depth, part in enumerate(parts[:-1]):
        node = _step(node, part, path, parts[: depth + 1], source)
    last = parts[-1]
    current = _step(node, last, path, parts, source)
    if isinstance(current, bool) or not isinstance(current, (int, float)):
        raise InvalidInputError(f"{source}: {path}: {current!r}: only a numeric key can be varied")
    node[last] = value
    return result


def _step(node: Any, part: str | int, path: str, prefix: list, source: str) -> Any:
    try:
        return node[part]
    except (KeyError, IndexError, TypeError):
        shown = _format(prefix)
        raise InvalidInputError(f"{source}: {path}: (missing): the file has no key {shown}") from None


def _format(parts: list) -> str:
    text = ""
    for part in parts:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else part)
    return text
