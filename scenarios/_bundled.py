"""The vehicle files shipped with the package (``scenarios/vehicles/*.toml``)."""

from __future__ import annotations

from pathlib import Path

VEHICLES_DIR = Path(__file__).resolve().parent / "vehicles"
"""Folder of the bundled vehicle files (installed as package data)."""

DEFAULT_VEHICLE = "tractor_semitrailer"
"""Stem of the default vehicle file: the paper's Fig. 4 loading of the tractor-semitrailer."""


def bundled_vehicles() -> dict[str, Path]:
    """Bundled vehicle files by stem, e.g. ``{"a_double": Path(...), ...}``, sorted by stem."""
    return {path.stem: path for path in sorted(VEHICLES_DIR.glob("*.toml"))}


def bundled_vehicle(stem: str = DEFAULT_VEHICLE) -> Path:
    """Path of one bundled vehicle file; an unknown stem raises ValueError listing the valid ones."""
    vehicles = bundled_vehicles()
    try:
        return vehicles[stem]
    except KeyError:
        raise ValueError(f"Invalid bundled vehicle {stem!r}. Valid names: {sorted(vehicles)}") from None


SCENARIOS_DIR = Path(__file__).resolve().parent
"""Folder of the bundled scenario files (``scenarios/*.toml``, installed as package data)."""

DEFAULT_SCENARIO = "quick"
"""Stem of the scenario the README's main command runs."""


def bundled_scenarios() -> dict[str, Path]:
    """Bundled scenario files by stem, sorted by stem."""
    return {path.stem: path for path in sorted(SCENARIOS_DIR.glob("*.toml"))}


def bundled_scenario(stem: str = DEFAULT_SCENARIO) -> Path:
    """Path of one bundled scenario file; an unknown stem raises InvalidInputError listing the valid ones."""
    from ._problems import InvalidInputError

    scenarios = bundled_scenarios()
    try:
        return scenarios[stem]
    except KeyError:
        raise InvalidInputError(
            f"{stem}: no such scenario file, and not a bundled scenario; bundled: {', '.join(scenarios)}"
        ) from None
