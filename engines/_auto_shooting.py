"""AUTO-07p's limit cycles against shooting on the native equations (the second truth).

:func:`shooting_check` finds, by a Poincare map and Newton's method on the compiled full
equations (``engines/_shooting.py``), the periodic orbit through each of a few of AUTO's cycles,
and compares their amplitudes and periods. Each search is bounded (articulation angles within
90 degrees, 30 Newton steps, ``budget_s`` of wall clock per cycle) and ends with a
:class:`~._shooting.ShootingError` "no cycle found near ..." otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ._auto_cycles import ContinuationResult, Cycle


@dataclass(frozen=True)
class ShootingComparison:
    """AUTO's cycle at one speed against the orbit found by shooting on the native equations.

    Relative differences are (AUTO - shooting) / shooting; amplitudes per coupled unit name.
    """

    speed_mps: float
    auto: Cycle
    shooting_period_s: float
    shooting_amplitude_rad: dict[str, float]
    newton_iterations: int

    @property
    def period_relative_difference(self) -> float:
        return (self.auto.period_s - self.shooting_period_s) / self.shooting_period_s

    @property
    def amplitude_relative_difference(self) -> dict[str, float]:
        return {
            name: (self.auto.amplitude_rad[name] - value) / value
            for name, value in self.shooting_amplitude_rad.items()
        }

    def document(self) -> dict[str, Any]:
        return {
            "speed_mps": self.speed_mps,
            "auto": self.auto.summary(),
            "shooting": {"period_s": self.shooting_period_s, "amplitude_rad": self.shooting_amplitude_rad},
            "period_relative_difference": self.period_relative_difference,
            "amplitude_relative_difference": self.amplitude_relative_difference,
            "newton_iterations": self.newton_iterations,
        }


def refined_amplitudes(rhs, state: np.ndarray, period: float, components) -> list[float]:
    """max |y_i(t)| over one period from ``state`` for each component i (DOP853 dense output at
    rtol 1e-12, maxima of 4001 samples refined by bounded scalar minimisation)."""
    from scipy.integrate import solve_ivp
    from scipy.optimize import minimize_scalar

    solution = solve_ivp(
        lambda t, y: rhs(y), (0.0, period), state, method="DOP853", rtol=1e-12, atol=1e-14, dense_output=True
    )
    times = np.linspace(0.0, period, 4001)
    samples = solution.sol(times)
    spacing = times[1] - times[0]
    result = []
    for i in components:
        k = int(np.argmax(np.abs(samples[i])))
        t0 = times[k]
        best = minimize_scalar(
            lambda t, i=i: -abs(solution.sol(t)[i]),
            bounds=(max(t0 - spacing, 0.0), min(t0 + spacing, period)),
            method="bounded",
            options={"xatol": 1e-10 * period},
        )
        result.append(max(float(-best.fun), float(np.abs(samples[i][k]))))
    return result


def branch_samples(result: ContinuationResult, count: int = 3) -> tuple[Cycle, ...]:
    """``count`` cycles of the branch evenly spread over its points (the Hopf point excluded)."""
    branch = result.branch
    if branch is None or len(branch) < 2:
        return ()
    picks = np.linspace(0, len(branch) - 1, count + 2)[1:-1].round().astype(int)
    return tuple(branch.cycle(int(k)) for k in sorted(set(picks.tolist())))


def shooting_check(
    result: ContinuationResult, vehicle, *, cycles=None, derivation=None, budget_s: float = 120.0
) -> tuple[ShootingComparison, ...]:
    """Shooting (Poincare map on phi_1 = 0 + Newton) at the speeds of ``cycles``.

    ``cycles`` defaults to ``result.labelled`` if there are any, else three branch points
    (:func:`branch_samples`); ``budget_s`` [s] bounds each cycle's search. Raises
    :class:`~._shooting.ShootingError` ("no cycle found near ...") if a search fails.
    """
    from combistab.derive import CompiledRHS, derive, vehicle_parameter_vector

    from ._shooting import ShootingError, articulation_bounds, periodic_orbit

    if cycles is None:
        cycles = result.labelled or branch_samples(result)
    if derivation is None:
        derivation = derive(vehicle, order=3)
    parameters = vehicle_parameter_vector(derivation, vehicle)
    compiled = CompiledRHS(derivation)
    comparisons = []
    for cycle in cycles:
        rhs = compiled.bound(cycle.speed_mps, parameters)
        states = tuple(derivation.states)
        try:
            orbit = periodic_orbit(
                rhs,
                cycle.section_state,
                cycle.period_s,
                bounds=articulation_bounds(states),
                budget_s=budget_s,
                names=states,
            )
        except ShootingError as error:
            raise ShootingError(
                f"no cycle found near AUTO's cycle at V = {cycle.speed_mps:.6g} m/s "
                f"(period {cycle.period_s:.6g} s): {error}"
            ) from None
        amplitudes = refined_amplitudes(rhs, orbit.state, orbit.period, range(len(result.unit_names)))
        comparisons.append(
            ShootingComparison(
                speed_mps=cycle.speed_mps,
                auto=cycle,
                shooting_period_s=orbit.period,
                shooting_amplitude_rad=dict(zip(result.unit_names, amplitudes, strict=True)),
                newton_iterations=orbit.iterations,
            )
        )
    return tuple(comparisons)


# -- text ----------------------------------------------------------------------------------------
