"""Lumped wheels: where each acts and the tyre parameters at its static load.

Each axle is two lumped wheels, left (y = +track/2) and right (y = -track/2), of n = tyres/2
tyres each. A wheel with static load Q has per-tyre load Fz = Q/n, cornering stiffness
C = n c(Fz), friction mu = mu(Fz), and the Schallamach-Turner ratio K = pi C / (4 mu Q).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ._problems import InputFileError, Problem
from ._static_loads import StaticLoads, UnitLoads, static_loads
from ._vehicle import TyreSpec, Unit, Vehicle

LEFT = 1
RIGHT = -1


@dataclass(frozen=True)
class Wheel:
    """One lumped wheel. Positions [m] in its unit's frame; loads [N]; stiffness [N/rad]."""

    unit_index: int
    axle_index: int
    side: int
    x_m: float
    y_m: float
    tyres: int
    load_N: float
    tyre_load_N: float
    tyre_cornering_stiffness_N_per_rad: float
    cornering_stiffness_N_per_rad: float
    mu: float
    tyre_model: str

    @property
    def K(self) -> float:
        """pi C / (4 mu Q), dimensionless."""
        return math.pi * self.cornering_stiffness_N_per_rad / (4.0 * self.mu * self.load_N)


def lumped_wheels(vehicle: Vehicle, loads: StaticLoads | None = None) -> tuple[Wheel, ...]:
    """All wheels of ``vehicle``, unit by unit, axle by axle, left before right."""
    problems: list[Problem] = []
    wheels = resolve_wheels(vehicle, loads or static_loads(vehicle), problems)
    if problems or wheels is None:
        raise InputFileError(vehicle.source, problems)
    return wheels


def resolve_wheels(vehicle: Vehicle, loads: StaticLoads, problems: list[Problem]) -> tuple[Wheel, ...] | None:
    """Like :func:`lumped_wheels`, appending a problem for every non-positive stiffness or mu."""
    before = len(problems)
    wheels = wheels_at_loads(
        list(enumerate(vehicle.units)), dict(enumerate(loads.units)), vehicle.tyre, problems
    )
    return None if len(problems) > before else tuple(wheels)


def wheels_at_loads(
    indexed_units: list[tuple[int, Unit]],
    loads: dict[int, UnitLoads],
    default_tyre: TyreSpec | None,
    problems: list[Problem],
) -> list[Wheel]:
    """Wheels of the units that have loads; axles without a usable tyre are skipped.

    ``default_tyre`` None (an invalid [tyre] table) skips every axle without its own tyre.
    """
    wheels: list[Wheel] = []
    for i, unit in indexed_units:
        unit_loads = loads.get(i)
        if unit_loads is None:
            continue
        for j, (axle, axle_load) in enumerate(zip(unit.axles, unit_loads.axle_loads_N, strict=True)):
            tyre = axle.tyre or default_tyre
            if tyre is None or not axle_load > 0.0:
                continue
            source = f"units[{i}].axles[{j}].tyre" if axle.tyre else "tyre"
            n = axle.tyres_per_wheel
            wheel_load = axle_load / 2.0
            fz = wheel_load / n
            c = tyre.cornering_stiffness(fz)
            mu = tyre.friction(fz)
            key = f"units[{i}].axles[{j}]"
            if not c > 0.0:
                problems.append(
                    Problem(
                        key,
                        f"Fz = {fz:.6g} N",
                        f"per-tyre cornering stiffness from {source}.cornering_stiffness is {c:.6g} N/rad; "
                        "must be > 0",
                    )
                )
            if not mu > 0.0:
                problems.append(
                    Problem(
                        key,
                        f"Fz = {fz:.6g} N",
                        f"per-tyre friction from {source}.friction is {mu:.6g}; must be > 0",
                    )
                )
            for side in (LEFT, RIGHT):
                wheels.append(
                    Wheel(
                        unit_index=i,
                        axle_index=j,
                        side=side,
                        x_m=axle.x_m,
                        y_m=side * axle.track_m / 2.0,
                        tyres=n,
                        load_N=wheel_load,
                        tyre_load_N=fz,
                        tyre_cornering_stiffness_N_per_rad=c,
                        cornering_stiffness_N_per_rad=n * c,
                        mu=mu,
                        tyre_model=tyre.model,
                    )
                )
    return wheels
