"""Periodic orbits by shooting: a Poincare map and Newton's method on the full equations.

The section is y[section] = 0, crossed upwards. Unknowns are the other components of the state
on the section; the map integrates y' = f(y) (SciPy ``solve_ivp``, DOP853 at tight tolerances)
from a point on the section to its next upward crossing. Newton's method solves P(x) = x with a
finite-difference Jacobian of P; stable and unstable cycles converge alike. The orbit's period,
Floquet multipliers (eigenvalues of dP/dx; the trivial multiplier 1 is not part of the map) and
the amplitude max |y_i(t)| of every component over one period are returned.

The search is bounded, so that a poor guess ends in a :class:`ShootingError` instead of a hang
(a Newton step far outside the model's range seeds a stiff integration that never ends):

- ``bounds``: the largest |y_i| allowed (e.g. 90 degrees on the articulation angles, see
  :func:`articulation_bounds`); a Newton iterate beyond them is rejected, and an integration
  that crosses them stops;
- ``max_iterations`` Newton steps, and ``budget_s`` [s] of wall clock for the whole search.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from ._engine import JACKKNIFE_RAD
from ._search import Deadline, SearchFailed

Rhs = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class PeriodicOrbit:
    """A periodic orbit: ``state`` on the section, ``period`` [s], per-component ``amplitude``
    (max |y_i| over the orbit), ``multipliers`` of the Poincare map, Newton ``iterations`` and
    the final residual |P(x) - x|."""

    state: np.ndarray
    period: float
    amplitude: np.ndarray
    multipliers: np.ndarray
    iterations: int
    residual: float


class ShootingError(SearchFailed):
    """Newton's method did not converge, left the bounds or the budget, or the trajectory never
    came back to the section."""


def articulation_bounds(state_names) -> np.ndarray:
    """Bounds (n_states,) for states named like ``derivation.states``: |phi_i| < 90 degrees (a
    jackknife), the rest free."""
    return np.array([JACKKNIFE_RAD if name.startswith("phi_") else np.inf for name in state_names])


def _outside(y: np.ndarray, bounds: np.ndarray, names) -> str:
    """'' if every |y_i| < bounds_i (and finite), else which component is outside and by how much."""
    for i in range(len(y)):
        if not abs(y[i]) < bounds[i]:
            return f"{names[i]} = {y[i]:.4g} beyond +-{bounds[i]:.4g}"
    return ""


class _BudgetSpent(Exception):
    """Raised from inside the integration when the search's deadline has passed."""


def _return(
    rhs: Rhs,
    y0: np.ndarray,
    section: int,
    period_guess: float,
    rtol: float,
    atol: float,
    bounds: np.ndarray | None = None,
    deadline: Deadline | None = None,
    names=(),
):
    def crossing(t, y):
        return y[section]

    crossing.direction = 1.0
    crossing.terminal = False
    events = [crossing]
    if bounds is not None:
        finite = np.isfinite(bounds)

        def leaves(t, y):
            return float(np.min(bounds[finite] - np.abs(y[finite]))) if finite.any() else 1.0

        leaves.terminal = True
        events.append(leaves)

    def f(t, y):
        if deadline is not None and deadline.spent():
            raise _BudgetSpent
        return rhs(y)

    solution = solve_ivp(
        f,
        (0.0, 3.0 * period_guess),
        y0,
        method="DOP853",
        rtol=rtol,
        atol=atol,
        events=events,
        dense_output=True,
    )
    times = [t for t in solution.t_events[0] if t > 0.25 * period_guess]
    if not times and bounds is not None and len(solution.t_events[1]):
        # Left the range before coming back (leaving it after the return does not matter).
        y = solution.y_events[1][0]
        i = int(np.argmin(np.where(np.isfinite(bounds), bounds - np.abs(y), np.inf)))
        raise ShootingError(
            f"the trajectory left the model's range at t = {solution.t_events[1][0]:.4g} s "
            f"({names[i]} reached {y[i]:+.4g}, the bound is +-{bounds[i]:.4g})"
        )
    if not times:
        raise ShootingError("the trajectory did not return to the section within 3 periods")
    t_return = times[0]
    return t_return, solution.sol(t_return), solution.sol


def periodic_orbit(
    rhs: Rhs,
    y0: np.ndarray,
    period_guess: float,
    *,
    section: int = 0,
    rtol: float = 1e-12,
    atol: float = 1e-14,
    tolerance: float = 1e-10,
    max_iterations: int = 30,
    bounds: np.ndarray | None = None,
    budget_s: float = float("inf"),
    names: tuple[str, ...] = (),
) -> PeriodicOrbit:
    """The periodic orbit through (near) ``y0``, which must lie on or near the section.

    ``bounds`` (shape like ``y0``, inf where free), ``max_iterations`` and ``budget_s`` [s]
    bound the search (module docstring); ``names`` name the components in messages. Raises
    :class:`ShootingError` with what went wrong.
    """
    y0 = np.array(y0, dtype=float)
    y0[section] = 0.0
    free = [i for i in range(len(y0)) if i != section]
    names = tuple(names) or tuple(f"y[{i}]" for i in range(len(y0)))
    if bounds is not None:
        bounds = np.asarray(bounds, dtype=float)
        if bounds.shape != y0.shape:
            raise ValueError(f"bounds must have shape {y0.shape}, got {bounds.shape}")
    deadline = Deadline(budget_s)
    try:
        return _newton(
            rhs,
            y0,
            free,
            section,
            period_guess,
            rtol,
            atol,
            tolerance,
            max_iterations,
            bounds,
            deadline,
            names,
        )
    except _BudgetSpent:
        raise ShootingError(f"the wall-clock budget of {budget_s:g} s was spent") from None


def _newton(
    rhs, y0, free, section, period_guess, rtol, atol, tolerance, max_iterations, bounds, deadline, names
):
    """The Newton iteration of :func:`periodic_orbit` (its arguments, checked)."""

    def poincare(x: np.ndarray) -> tuple[np.ndarray, float]:
        y = np.zeros_like(y0)
        y[free] = x
        t, y_back, _ = _return(rhs, y, section, period_guess, rtol, atol, bounds, deadline, names)
        return y_back[free], t

    x = y0[free]
    for iteration in range(1, max_iterations + 1):  # noqa: B007 - reported after the loop
        if bounds is not None:
            y = np.zeros_like(y0)
            y[free] = x
            if where := _outside(y, bounds, names):
                raise ShootingError(
                    f"Newton iterate {iteration - 1} left the model's range ({where})"
                    if iteration > 1
                    else f"the start is outside the model's range ({where})"
                )
        image, period = poincare(x)
        residual = image - x
        if np.max(np.abs(residual)) <= tolerance * max(1.0, np.max(np.abs(x))):
            break
        jacobian = np.zeros((len(free), len(free)))
        for j in range(len(free)):
            h = 1e-7 * max(1.0, abs(x[j]))
            shifted = x.copy()
            shifted[j] += h
            jacobian[:, j] = (poincare(shifted)[0] - image) / h
        x = x - np.linalg.solve(jacobian - np.eye(len(free)), residual)
        period_guess = period
    else:
        raise ShootingError(f"Newton did not converge in {max_iterations} iterations (residual {residual})")
    y = np.zeros_like(y0)
    y[free] = x
    period, _, dense = _return(rhs, y, section, period_guess, rtol, atol, bounds, deadline, names)
    samples = dense(np.linspace(0.0, period, 4001))
    monodromy = np.zeros((len(free), len(free)))
    for j in range(len(free)):
        h = 1e-7 * max(1.0, abs(x[j]))
        shifted = x.copy()
        shifted[j] += h
        monodromy[:, j] = (poincare(shifted)[0] - poincare(x)[0]) / h
    return PeriodicOrbit(
        state=y,
        period=float(period),
        amplitude=np.max(np.abs(samples), axis=1),
        multipliers=np.linalg.eigvals(monodromy),
        iterations=iteration,
        residual=float(np.max(np.abs(residual))),
    )
