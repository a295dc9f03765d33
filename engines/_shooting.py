"""Periodic orbits by shooting: a Poincare map and Newton's method on the full equations.

The section is y[section] = 0, crossed upwards. Unknowns are the other components of the state
on the section; the map integrates y' = f(y) (SciPy ``solve_ivp``, DOP853 at tight tolerances)
from a point on the section to its next upward crossing. Newton's method solves P(x) = x with a
finite-difference Jacobian of P; stable and unstable cycles converge alike. The orbit's period,
Floquet multipliers (eigenvalues of dP/dx; the trivial multiplier 1 is not part of the map) and
the amplitude max |y_i(t)| of every component over one period are returned.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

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


class ShootingError(RuntimeError):
    """Newton's method did not converge, or the trajectory never came back to the section."""


def _return(rhs: Rhs, y0: np.ndarray, section: int, period_guess: float, rtol: float, atol: float):
    def crossing(t, y):
        return y[section]

    crossing.direction = 1.0
    crossing.terminal = False
    solution = solve_ivp(
        lambda t, y: rhs(y),
        (0.0, 3.0 * period_guess),
        y0,
        method="DOP853",
        rtol=rtol,
        atol=atol,
        events=crossing,
        dense_output=True,
    )
    times = [t for t in solution.t_events[0] if t > 0.25 * period_guess]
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
) -> PeriodicOrbit:
    """The periodic orbit through (near) ``y0``, which must lie on or near the section."""
    y0 = np.array(y0, dtype=float)
    y0[section] = 0.0
    free = [i for i in range(len(y0)) if i != section]

    def poincare(x: np.ndarray) -> tuple[np.ndarray, float]:
        y = np.zeros_like(y0)
        y[free] = x
        t, y_back, _ = _return(rhs, y, section, period_guess, rtol, atol)
        return y_back[free], t

    x = y0[free]
    for iteration in range(1, max_iterations + 1):  # noqa: B007 - reported after the loop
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
    period, _, dense = _return(rhs, y, section, period_guess, rtol, atol)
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
