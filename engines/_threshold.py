"""The disturbance threshold below the critical speed (the paper's Fig. 5 cases).

Below a subcritical Hopf point the straight-line motion is stable, but an unstable limit cycle
surrounds it: a disturbance smaller than the cycle decays, a larger one grows. Along a chosen
direction e in state space (by default the critical eigenvector, scaled so that its phi_1
component is 1 at the phase of maximum phi_1), the threshold is the amplitude a* where runs
from y0 = a e change from decaying to growing. It is found by bisection on a:

1. A run from a e *grows* if it diverges (jackknife, a wheel rolling backwards) or its last
   peak of |phi_1| exceeds ``grow_factor`` a; it *decays* if its last peak is below
   ``decay_factor`` a; otherwise (it lingers near the cycle for the whole run) it is
   *undecided* and the bisection stops, reporting the bracket it reached. The decision time
   is when the peaks last crossed that level.
2. Peaks in the first ``settle_s`` seconds are ignored: the start is not on the cycle's
   stable manifold's normal direction, and the first swing can overshoot either way.
3. A run that *failed* (its integrator gave up, e.g. Exudyn's Newton) decides nothing and is
   never counted as an outcome: the search raises :class:`~._search.EngineRunFailed` (an
   interrupt passes through as ``KeyboardInterrupt``). The search has a wall-clock budget
   (``budget_s``, shared by its runs): when it is spent, or a run times out, the search stops
   with status ``timeout`` and the bracket it reached.

Near a* a run leaves the cycle like exp(|mu| t), mu the cycle's unstable Floquet exponent
(about twice the linear decay rate): the run length bounds how fine the bracket can get.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ._engine import Engine, RunResult, Status
from ._search import Deadline, EngineRunFailed

GROWS, DECAYS, UNDECIDED, NOT_RUN = "grows", "decays", "undecided", "not run"

CONVERGED, TIMEOUT, MAX_RUNS, UNBRACKETED = "converged", "timeout", "max_runs", "unbracketed"
"""How a bisection ended (besides ``UNDECIDED``: on a run that lingered near the cycle)."""


def classify(
    result: RunResult,
    amplitude: float,
    *,
    state: str = "phi_1",
    settle_s: float = 5.0,
    grow_factor: float = 1.5,
    decay_factor: float = 0.5,
) -> tuple[str, float]:
    """(outcome, time it was decided [s]) of a run started at ``amplitude`` (see the module doc).

    Raises :class:`~._search.EngineRunFailed` for a failed run: a failure is no outcome.
    """
    if result.status is Status.FAILED:
        raise EngineRunFailed(
            f"the {result.engine} run from a = {amplitude:.6g} rad at V = {result.speed_mps:.6g} m/s "
            f"failed: {result.message}"
        )
    if result.status is Status.DIVERGED:
        return GROWS, float(result.t[-1]) if len(result.t) else 0.0
    if result.status is not Status.COMPLETED:
        # A timed-out run decides nothing; the bisection stops on it.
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
    before reaching the requested tolerance, and ``status`` says why (``converged``,
    ``undecided``, ``max_runs``, ``timeout``, ``unbracketed``) with ``message``. An end never
    established (no decaying or no growing start found) is NaN.
    """

    engine: str
    speed_mps: float
    decays_rad: float
    grows_rad: float
    converged: bool
    runs: list[ThresholdRun] = field(default_factory=list)
    status: str = CONVERGED
    message: str = ""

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
    budget_s: float = float("inf"),
    run_budget_s: float = 300.0,
) -> Threshold:
    """Bisect the start amplitude a of y0 = a ``direction`` between decay and growth.

    ``guess_rad`` (e.g. the predicted unstable-cycle amplitude) seeds the search: a start at
    guess / 2 must decay (halved until it does), then the amplitude rises by factors of
    ``step_factor`` (up to ``max_amplitude_rad``) until a start grows, so the bracket holds the
    *smallest* growing amplitude: far above the cycle the basin of the straight line can have
    further islands along the ray (a start at 0.43 rad decays at V_c - 3 m/s on the default
    vehicle while 0.22 rad grows), and a wide first bracket would bisect onto one of them.
    Stops when the bracket is narrower than ``rtol`` relative, on an undecided run, after
    ``max_runs`` runs, or when the wall-clock ``budget_s`` [s] of the whole search is spent
    (each run gets at most ``run_budget_s`` of it). Raises :class:`~._search.EngineRunFailed`
    if a run fails.
    """
    direction = np.asarray(direction, dtype=float)
    deadline = Deadline(budget_s)
    runs: list[ThresholdRun] = []
    timed_out = []

    def outcome(amplitude: float) -> str:
        if deadline.spent():
            timed_out.append(f"the wall-clock budget of {budget_s:g} s was spent")
            return UNDECIDED
        budget = min(run_budget_s, deadline.remaining())
        result = engine.run(speed_mps, amplitude * direction, duration_s, outputs=False, budget_s=budget)
        verdict, when = classify(result, amplitude)
        runs.append(ThresholdRun(amplitude, verdict, when, result.wall_seconds))
        if result.status is Status.TIMEOUT:
            timed_out.append(
                f"the wall-clock budget of {budget_s:g} s was spent"
                if deadline.spent()
                else f"the run from a = {amplitude:.6g} rad timed out ({result.message})"
            )
        return verdict

    def finish(low: float, high: float, status: str) -> Threshold:
        if timed_out:
            status = TIMEOUT
        where = f"at V = {speed_mps:.6g} m/s after {len(runs)} runs"
        message = {
            CONVERGED: f"bracket narrower than {rtol:g} relative {where}",
            UNDECIDED: f"a run lingered near the cycle (neither grew nor decayed) {where}",
            MAX_RUNS: f"the {max_runs} runs allowed were spent {where}",
            TIMEOUT: f"{timed_out[0] if timed_out else 'timeout'} {where}; raise the budget to search longer",
            UNBRACKETED: f"no start {'decays' if low != low else 'grows'} along the direction "
            f"(up to {max_amplitude_rad:g} rad) {where}",
        }[status]
        return Threshold(engine.name, speed_mps, low, high, status == CONVERGED, runs, status, message)

    low = 0.5 * guess_rad
    while (verdict := outcome(low)) != DECAYS:
        if verdict == UNDECIDED or len(runs) >= max_runs:
            return finish(
                float("nan"),
                low if verdict == GROWS else float("nan"),
                UNDECIDED if verdict == UNDECIDED else MAX_RUNS,
            )
        low = 0.5 * low
    high = min(step_factor * low, max_amplitude_rad)
    while (verdict := outcome(high)) != GROWS:
        if verdict == UNDECIDED or high >= max_amplitude_rad or len(runs) >= max_runs:
            status = (
                UNDECIDED if verdict == UNDECIDED else UNBRACKETED if high >= max_amplitude_rad else MAX_RUNS
            )
            return finish(high if verdict == DECAYS else low, float("nan"), status)
        low, high = high, min(step_factor * high, max_amplitude_rad)
    while (high - low) > rtol * 0.5 * (high + low):
        if len(runs) >= max_runs:
            return finish(low, high, MAX_RUNS)
        middle = 0.5 * (low + high)
        verdict = outcome(middle)
        if verdict == UNDECIDED:
            return finish(low, high, UNDECIDED)
        low, high = (middle, high) if verdict == DECAYS else (low, middle)
    return finish(low, high, CONVERGED)
