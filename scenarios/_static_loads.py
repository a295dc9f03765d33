"""Static vertical loads of every axle and hitch, from force and pitch-moment balance.

Units are solved from the last to the first. Unit i carries its weight W = m g at ``cm_x_m`` and,
at ``rear_hitch_x_m``, the load R that the next unit puts on its front hitch (zero for a drawbar).
Its supports are its axles and, where ``front_hitch_carries_load``, its front hitch (x = 0):

- two supports: determinate, the lever rule;
- one support (a single-axle dolly on a drawbar): the resultant of W and R must act within
  :data:`SINGLE_SUPPORT_TOLERANCE_M` of it, and it carries W + R;
- three or more: every axle gives ``static_load_N``; a loaded front hitch takes the rest of the
  vertical force, and the given loads must balance the unit within
  :data:`INDETERMINATE_BALANCE_TOLERANCE` (0.1 %): the vertical-force residual relative to W + R,
  and the pitch-moment residual relative to (W + R) times the span of the supports.

A support load that comes out zero or negative is an error (the unit would tip).
"""

from __future__ import annotations

from dataclasses import dataclass

from ._problems import InputFileError, Problem
from ._vehicle import Unit, Vehicle

STANDARD_GRAVITY_M_PER_S2 = 9.80665
"""g used for static loads [m/s^2] (standard gravity, ISO 80000-3)."""

SINGLE_SUPPORT_TOLERANCE_M = 1e-3
"""How far [m] a single-support unit's load resultant may lie from its axle (vehicle-format.md)."""

INDETERMINATE_BALANCE_TOLERANCE = 1e-3
"""Relative residual allowed for given loads of an indeterminate unit (vehicle-format.md: 0.1 %)."""

_COINCIDENT_M = 1e-9


@dataclass(frozen=True)
class UnitLoads:
    """Vertical loads [N] on one unit's supports (upward on the unit, so positive).

    ``front_hitch_load_N`` is None for the towing unit and 0.0 for a drawbar;
    ``rear_hitch_load_N`` is what the next unit presses down on the rear hitch (0.0 if none).
    """

    front_hitch_load_N: float | None
    rear_hitch_load_N: float
    axle_loads_N: tuple[float, ...]


@dataclass(frozen=True)
class StaticLoads:
    """The static loads of a whole vehicle, one :class:`UnitLoads` per unit, towing unit first."""

    gravity_m_per_s2: float
    units: tuple[UnitLoads, ...]

    @property
    def total_axle_load_N(self) -> float:
        """Sum of all axle loads [N]; equals the vehicle's weight."""
        return sum(sum(u.axle_loads_N) for u in self.units)


def static_loads(vehicle: Vehicle, *, gravity_m_per_s2: float = STANDARD_GRAVITY_M_PER_S2) -> StaticLoads:
    """The static loads of ``vehicle``; a unit that cannot be balanced raises InputFileError."""
    problems: list[Problem] = []
    loads = solve_static_loads(vehicle, problems, gravity_m_per_s2=gravity_m_per_s2)
    if problems or loads is None:
        raise InputFileError(vehicle.source, problems)
    return loads


def solve_static_loads(
    vehicle: Vehicle, problems: list[Problem], *, gravity_m_per_s2: float = STANDARD_GRAVITY_M_PER_S2
) -> StaticLoads | None:
    """Like :func:`static_loads`, but appends problems to ``problems`` and returns None on failure."""
    before = len(problems)
    solved = solve_chain(list(enumerate(vehicle.units)), problems, gravity_m_per_s2=gravity_m_per_s2)
    if len(problems) > before or len(solved) != len(vehicle.units):
        return None
    return StaticLoads(
        gravity_m_per_s2=gravity_m_per_s2, units=tuple(solved[i] for i in range(len(vehicle.units)))
    )


def solve_chain(
    indexed_units: list[tuple[int, Unit]],
    problems: list[Problem],
    *,
    gravity_m_per_s2: float = STANDARD_GRAVITY_M_PER_S2,
) -> dict[int, UnitLoads]:
    """Loads of consecutive units ``(index in the file, unit)``, ending with the last unit.

    Units are solved last first. A unit whose loads break a rule but are still defined (it
    tips, its given loads do not balance) does not stop the units ahead of it from being
    checked; one whose loads are undefined (two supports at one place) does.
    """
    solved: dict[int, UnitLoads] = {}
    rear_load = 0.0
    for index, unit in reversed(indexed_units):
        loads = _solve_unit(index, unit, rear_load, gravity_m_per_s2, problems)
        if loads is None:
            break
        solved[index] = loads
        rear_load = loads.front_hitch_load_N or 0.0
    return solved


def _solve_unit(
    index: int, unit: Unit, rear_load: float, g: float, problems: list[Problem]
) -> UnitLoads | None:
    path = f"units[{index}]"
    weight = unit.mass_kg * g
    rear_x = unit.rear_hitch_x_m if unit.rear_hitch_x_m is not None else 0.0
    applied = weight + rear_load  # total downward force [N]
    moment = weight * unit.cm_x_m + rear_load * rear_x  # its moment sum(F x) about the origin [N m]

    keys = [f"{path}.axles[{j}]" for j in range(len(unit.axles))]
    xs = [axle.x_m for axle in unit.axles]
    if unit.front_hitch_carries_load:
        keys.insert(0, f"{path}.front_hitch_carries_load")
        xs.insert(0, 0.0)

    if len(xs) == 1:
        loads = [applied]
        resultant_x = moment / applied
        if abs(resultant_x - xs[0]) > SINGLE_SUPPORT_TOLERANCE_M:
            problems.append(
                Problem(
                    f"{keys[0]}.x_m",
                    repr(xs[0]),
                    f"{path} rests on this one axle, so its load resultant must act within 1 mm of it; "
                    f"it acts at x = {resultant_x:.6g} m (weight and rear-hitch load)",
                )
            )
    elif len(xs) == 2:
        (xa, xb) = xs
        if abs(xa - xb) < _COINCIDENT_M:
            problems.append(
                Problem(
                    f"{keys[1]}.x_m",
                    repr(xb),
                    f"{path}'s two supports are at the same x, so their loads are indeterminate",
                )
            )
            return None
        load_a = (moment - applied * xb) / (xa - xb)
        loads = [load_a, applied - load_a]
    else:
        loads = _given_loads(path, unit, applied, moment, xs, problems)

    for key, load in zip(keys, loads, strict=True):
        if not load > 0.0:
            problems.append(
                Problem(key, f"{load:.6g} N", "computed static load must be > 0, or the unit would tip")
            )
    if unit.front_hitch_carries_load:
        front, axle_loads = loads[0], loads[1:]
    else:
        front, axle_loads = (None if unit.is_towing else 0.0), loads
    return UnitLoads(front_hitch_load_N=front, rear_hitch_load_N=rear_load, axle_loads_N=tuple(axle_loads))


def _given_loads(
    path: str, unit: Unit, applied: float, moment: float, xs: list[float], problems: list[Problem]
) -> list[float]:
    """Support loads of an indeterminate unit from its axles' static_load_N, checked for balance."""
    given = [axle.static_load_N for axle in unit.axles]
    axle_moment = sum(q * axle.x_m for q, axle in zip(given, unit.axles, strict=True))
    span = max(xs) - min(xs)
    force_limit = INDETERMINATE_BALANCE_TOLERANCE * applied
    moment_limit = INDETERMINATE_BALANCE_TOLERANCE * applied * span
    moment_residual = axle_moment - moment  # the hitch, at x = 0, adds no moment
    failures = []
    if unit.front_hitch_carries_load:
        loads = [applied - sum(given), *given]
    else:
        loads = list(given)
        force_residual = sum(given) - applied
        if abs(force_residual) > force_limit:
            failures.append(f"vertical force residual {force_residual:.6g} N exceeds {force_limit:.6g} N")
    if abs(moment_residual) > moment_limit:
        failures.append(f"pitch moment residual {moment_residual:.6g} N m exceeds {moment_limit:.6g} N m")
    if failures:
        problems.append(
            Problem(
                f"{path}.axles",
                "[" + ", ".join(f"{q!r}" for q in given) + "] N",
                f"the given static_load_N do not balance {path} within 0.1 %: " + "; ".join(failures),
            )
        )
    return loads
