"""Checks of command-line arguments, made before a command does any work.

Each check names the option, the value as given and the rule, and raises
:class:`~combistab.scenarios._problems.InvalidInputError` (the CLI prints it and exits 2).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path

from ._problems import InvalidInputError


def finite_number(
    option: str,
    value: float,
    *,
    unit: str,
    above: float | None = None,
    below: float | None = None,
    at_least: float | None = None,
    at_most: float | None = None,
    why: str = "",
) -> float:
    """``value`` if it is finite and within the bounds (``above`` and ``below`` exclusive, the
    others inclusive)."""
    suffix = f" ({why})" if why else ""
    if not math.isfinite(value):
        raise InvalidInputError(f"{option} {value:g}: must be a finite number (in {unit})")
    if above is not None and not value > above:
        raise InvalidInputError(f"{option} {value:g}: must be > {above:g} {unit}{suffix}")
    if below is not None and not value < below:
        raise InvalidInputError(f"{option} {value:g}: must be < {below:g} {unit}{suffix}")
    if at_least is not None and not value >= at_least:
        raise InvalidInputError(f"{option} {value:g}: must be >= {at_least:g} {unit}{suffix}")
    if at_most is not None and not value <= at_most:
        raise InvalidInputError(f"{option} {value:g}: must be <= {at_most:g} {unit}{suffix}")
    return value


def state_values(option: str, texts: Sequence[str], states: Sequence[str]) -> dict[str, float]:
    """``STATE=NUMBER`` texts as {state: value}: known states, finite numbers, each state once."""
    values: dict[str, float] = {}
    for text in texts:
        name, equals, number = text.partition("=")
        if not equals:
            raise InvalidInputError(f"{option} {text}: expected STATE=NUMBER, e.g. {states[-1]}=0.01")
        if name not in states:
            valid = ", ".join(states)
            raise InvalidInputError(f"{option} {text}: unknown state {name!r}; valid states: {valid}")
        if name in values:
            raise InvalidInputError(f"{option} {text}: state {name!r} is given twice")
        try:
            value = float(number)
        except ValueError:
            raise InvalidInputError(f"{option} {text}: expected STATE=NUMBER, e.g. {name}=0.01") from None
        if not math.isfinite(value):
            raise InvalidInputError(f"{option} {text}: the value must be a finite number")
        values[name] = value
    return values


def _existing_ancestor(path: Path) -> Path:
    """The nearest of ``path``'s parents that exists (the current folder at the latest)."""
    for parent in path.absolute().parents:
        if parent.exists():
            return parent
    return Path("/")


def _creatable(option: str, path: Path) -> None:
    """``path``'s missing parents can be created: the nearest existing one is a writable folder."""
    ancestor = _existing_ancestor(path)
    if not ancestor.is_dir():
        raise InvalidInputError(f"{option} {path}: {ancestor} is a file, not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise InvalidInputError(f"{option} {path}: the folder {ancestor} is not writable")


def output_file(option: str, text: str, *, sibling_suffix: str | None = None) -> Path:
    """A file the command will write (its missing parent folders are created).

    ``sibling_suffix``: the command also writes the same path with this suffix (e.g. ``.csv``
    beside a recording), which must be a different file and not a folder either; an existing
    sibling is replaced only as part of the pair the command writes (both exist: a previous
    output), never alone (the user's own file under that name).
    """
    path = Path(text)
    if path.is_dir():
        raise InvalidInputError(f"{option} {text}: is a folder; give a file name, e.g. {path / 'run.rrd'}")
    if sibling_suffix is not None:
        sibling = path.with_suffix(sibling_suffix)
        if sibling == path:
            raise InvalidInputError(
                f"{option} {text}: must not end in {sibling_suffix} (that file is written beside it)"
            )
        if sibling.is_dir():
            raise InvalidInputError(f"{option} {text}: {sibling}, written beside it, is a folder")
        if sibling.exists() and not path.exists():
            raise InvalidInputError(
                f"{option} {text}: {sibling} exists and would be replaced ({sibling.name} is written "
                f"beside {path.name}; an existing one is replaced only together with its {path.name}): "
                "move it away or choose another name"
            )
        if sibling.exists() and not os.access(sibling, os.W_OK):
            raise InvalidInputError(f"{option} {text}: {sibling}, written beside it, is not writable")
    if path.exists() and not os.access(path, os.W_OK):
        raise InvalidInputError(f"{option} {text}: the file exists and is not writable")
    _creatable(option, path)
    return path


def output_folder(option: str, text: str) -> Path:
    """A folder the command will write into (created with its parents if missing)."""
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise InvalidInputError(f"{option} {text}: is a file, not a folder")
    if path.is_dir():
        if not os.access(path, os.W_OK | os.X_OK):
            raise InvalidInputError(f"{option} {text}: the folder is not writable")
        return path
    _creatable(option, path)
    return path


def disturbed_state(texts: Sequence[str] | None, states: Sequence[str]):
    """The initial state (n_states,) of ``--disturbance STATE=VALUE`` options, zero elsewhere.

    Without any, a kick of 0.01 on the first rate state that exists (dphi_1; r on a single unit).
    """
    import numpy as np
    from combistab.engines import kick_state

    initial = np.zeros(len(states))
    default = f"{kick_state(tuple(states))}=0.01"
    for name, value in state_values("--disturbance", texts or [default], states).items():
        initial[list(states).index(name)] = value
    return initial


def speed_range_option(text: str) -> tuple[float, float]:
    """LOW:HIGH [m/s]: finite, 0 < LOW < HIGH, and no wider than the stability grid samples
    (:func:`combistab.derive._linear_stability.check_speed_range`); else InvalidInputError."""
    from combistab.derive._linear_stability import check_speed_range

    try:
        low, high = (float(x) for x in text.split(":"))
    except ValueError:
        raise InvalidInputError(f"--speed-range {text}: expected LOW:HIGH in m/s, e.g. 1:60") from None
    if not (math.isfinite(low) and math.isfinite(high)):
        raise InvalidInputError(f"--speed-range {text}: LOW and HIGH must be finite numbers")
    if not 0 < low < high:
        raise InvalidInputError(f"--speed-range {text}: need 0 < LOW < HIGH")
    try:
        return check_speed_range((low, high))
    except ValueError as error:
        raise InvalidInputError(f"--speed-range {text}: {error}") from None
