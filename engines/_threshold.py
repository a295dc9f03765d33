"""The disturbance threshold below the critical speed (the paper's Fig. 5 cases).

Below a subcritical Hopf point the straight-line motion is stable, but an unstable limit cycle
surrounds it: a disturbance smaller than the cycle decays, a larger one grows. Along a chosen
direction e in state space (by default the critical eigenvector, scaled so that its phi_1
component is 1 at the phase of maximum phi_1), the threshold is the amplitude a* where runs
from y0 = a e change from decaying to growing. It is found by bisection on a:

1. A run from a e *grows* if it diverges (jackknife, a wheel rolling backwards) or its last
   peak of |phi_1| exceeds ``grow_factor`` a; it *decays* if its last peak is below
   ``decay_factor`` a; otherwise (it lingers near the cycle for the whole run, or timed out) it
   is *undecided* and the bisection stops, reporting the bracket it reached. The decision time
   is when the peaks last crossed that level.
2. Peaks in the first ``settle_s`` seconds are ignored: the start is not on the cycle's
   stable manifold's normal direction, and the first swing can overshoot either way.

Near a* a run leaves the cycle like exp(|mu| t), mu the cycle's unstable Floquet exponent
(about twice the linear decay rate): the run length bounds how fine the bracket can get.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ._engine import Engine, RunResult, Status

GROWS, DECAYS, UNDECIDED, NOT_RUN = "grows", "decays", "undecided", "not run"


def classify(
    result: RunResult,
    amplitude: float,
    *,
    state: str = "phi_1",
    settle_s: float = 5.0,
    grow_factor: float = 1.5,
    decay_factor: float = 0.5,
) -> tuple[str, float]:
    """(outcome, time it was decided [s]) of a run started at ``amplitude`` (see the module doc)."""
    if result.status is Status.DIVERGED:
        return GROWS, float(result.t[-1]) if len(result.t) else 0.0
    if result.status is not Status.COMPLETED:
        # A timed-out or failed run decides nothing; the bisection stops on it.
        return UNDECIDED, float(result.t[-1]) if len(result.t) else 0.0
    t, y = result.t, np.abs(result.state(state))
    peaks = np.flatnonzero((y[1:-1] > y[:-2]) & (y[1:-1] >= y[2:])) + 1
    peaks = peaks[t[peaks] > settle_s]
    if not len(peaks):
        return UNDECIDED, float(t[-1])
    # Judged by where the run ends up, not by its first swings: at large amplitude the start (the
    # linear mode shape) is far from the cycle's, and phi_1 may first shrink and then grow.
    last = y[peaks[-1]]
    if last < decay_factor * amplitude:
        above = np.flatnonzero(y[peaks] >= decay_factor * amplitude)
        return DECAYS, float(t[peaks[above[-1] + 1]] if len(above) else t[peaks[0]])
    if last > grow_factor * amplitude:
        below = np.flatnonzero(y[peaks] <= grow_factor * amplitude)
        return GROWS, float(t[peaks[below[-1] + 1]] if len(below) else t[peaks[0]])
    return UNDECIDED, float(t[-1])


@dataclass(frozen=True)
class ThresholdRun:
    """One run of the bisection: start amplitude [rad], outcome, decision time [s], wall [s]."""

    amplitude_rad: float
    outcome: str
    decided_at_s: float
    wall_seconds: float


@dataclass(frozen=True)
class Threshold:
    """The threshold amplitude of phi_1 [rad] between ``decays_rad`` and ``grows_rad``.

    ``threshold_rad`` is the bracket's midpoint; ``converged`` is False when the bisection stopped
    on an undecided run (or ran out of runs) before reaching the requested tolerance. An end
    never established (no decaying or no growing start found) is NaN.
    """

    engine: str
    speed_mps: float
    decays_rad: float
    grows_rad: float
    converged: bool
    runs: list[ThresholdRun] = field(default_factory=list)

    @property
    def threshold_rad(self) -> float:
        return 0.5 * (self.decays_rad + self.grows_rad)

    @property
    def relative_width(self) -> float:
        return (self.grows_rad - self.decays_rad) / self.threshold_rad


def disturbance_threshold(
    engine: Engine,
    speed_mps: float,
    direction: np.ndarray,
    guess_rad: float,
    *,
    duration_s: float = 120.0,
    rtol: float = 2e-3,
    max_runs: int = 30,
    max_amplitude_rad: float = 1.2,
    step_factor: float = 1.25,
) -> Threshold:
    """Bisect the start amplitude a of y0 = a ``direction`` between decay and growth.

    ``guess_rad`` (e.g. the predicted unstable-cycle amplitude) seeds the search: a start at
    guess / 2 must decay (halved until it does), then the amplitude rises by factors of
    ``step_factor`` (up to ``max_amplitude_rad``) until a start grows, so the bracket holds the
    *smallest* growing amplitude: far above the cycle the basin of the straight line can have
    further islands along the ray (a start at 0.43 rad decays at V_c - 3 m/s on the default
    vehicle while 0.22 rad grows), and a wide first bracket would bisect onto one of them.
    Stops when the bracket is narrower than ``rtol`` relative, on an undecided run, or after
    ``max_runs`` runs.
    """
    direction = np.asarray(direction, dtype=float)
    runs: list[ThresholdRun] = []

    def outcome(amplitude: float) -> str:
        result = engine.run(speed_mps, amplitude * direction, duration_s, outputs=False)
        verdict, when = classify(result, amplitude)
        runs.append(ThresholdRun(amplitude, verdict, when, result.wall_seconds))
        return verdict

    def finish(low: float, high: float, converged: bool) -> Threshold:
        return Threshold(engine.name, speed_mps, low, high, converged, runs)

    low = 0.5 * guess_rad
    while (verdict := outcome(low)) != DECAYS:
        if verdict == UNDECIDED or len(runs) >= max_runs:
            return finish(float("nan"), low if verdict == GROWS else float("nan"), False)
        low = 0.5 * low
    high = min(step_factor * low, max_amplitude_rad)
    while (verdict := outcome(high)) != GROWS:
        if verdict == UNDECIDED or high >= max_amplitude_rad or len(runs) >= max_runs:
            return finish(high if verdict == DECAYS else low, float("nan"), False)
        low, high = high, min(step_factor * high, max_amplitude_rad)
    while (high - low) > rtol * 0.5 * (high + low):
        if len(runs) >= max_runs:
            return finish(low, high, False)
        middle = 0.5 * (low + high)
        verdict = outcome(middle)
        if verdict == UNDECIDED:
            return finish(low, high, False)
        low, high = (middle, high) if verdict == DECAYS else (low, middle)
    return finish(low, high, True)
