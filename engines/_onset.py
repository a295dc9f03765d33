"""Simulated onset speed: the forward speed where small disturbances stop decaying.

The growth rate sigma(V) of a small disturbance (a kick of ``disturbance`` on one rate state,
by default the first that exists: dphi_1, or r on a single unit) comes from its time history
after the first transient (the first ``discard_s`` seconds), by one of two methods that suit the
critical mode:

- ``oscillation`` (a flutter, a Hopf point): the peaks of |phi_1| (local maxima, refined by a
  parabola through the three samples around each) are fitted by least squares,
  log|peak| = log a + sigma t; it needs at least 4 peaks (a slow flutter needs a longer run);
- ``divergence`` (a real eigenvalue crossing zero: no oscillation to take peaks of): the log of
  the state's norm |y(t)| over every sample, log|y| = log a + sigma t (late in the run the
  slowest mode is all that is left);
- ``modal`` (either kind, for long chains): the linear map between successive samples of all
  states is fitted and sigma is the real part of its dominant mode (:func:`modal_growth_rate`).
  On the tractor-semitrailer and the A-double the peak fit is exact to ~1e-8; on 6- and 8-unit
  chains other lightly damped modes bias the peaks of |phi_1| (onset 5 % and 2 % above V_c),
  the modal fit is within ~1e-7.

The onset speed is the root of sigma(V), bracketed around a starting guess (the predicted V_c)
and refined by secant steps (the Illinois variant of regula falsi, so the bracket shrinks from
both sides); its uncertainty is the fit's standard error of sigma divided by d sigma / dV, plus
the final bracket width. The search is bounded (``max_runs``, a wall-clock ``budget_s``) and
ends with :class:`~._search.SearchTimeout`, :class:`~._search.EngineRunFailed` or
:class:`~._search.SearchFailed` (with what to change) instead of a traceback or a hang.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ._engine import Engine, RunResult, Status
from ._search import Deadline, EngineRunFailed, SearchFailed, SearchTimeout

METHODS = ("oscillation", "divergence", "modal")
"""The growth-rate fits (module docstring)."""


@dataclass(frozen=True)
class GrowthRate:
    """sigma [1/s] with its standard error, from ``peaks`` peaks."""

    sigma_per_s: float
    standard_error_per_s: float
    peaks: int


def _line_fit(times: np.ndarray, logs: np.ndarray) -> tuple[float, float]:
    """(slope, its standard error) of the least-squares line through (times, logs)."""
    design = np.column_stack([np.ones_like(times), times])
    coefficients, residuals, _, _ = np.linalg.lstsq(design, logs, rcond=None)
    dof = max(1, len(times) - 2)
    variance = (residuals[0] / dof if len(residuals) else 0.0) * np.linalg.inv(design.T @ design)[1, 1]
    return float(coefficients[1]), float(np.sqrt(max(variance, 0.0)))


def divergence_rate(result: RunResult, *, discard_s: float = 10.0) -> GrowthRate:
    """Growth rate of a non-oscillating (real) mode: log|y(t)| fitted after ``discard_s`` [s].

    ``peaks`` counts the samples fitted. Raises ValueError (saying what to change) if the run
    did not complete or leaves fewer than 10 samples after ``discard_s``.
    """
    if result.status is not Status.COMPLETED:
        raise ValueError(
            f"a growth rate needs a completed run, this one ended {result.status.value}: {result.message}"
        )
    norm = np.linalg.norm(result.x, axis=1)
    keep = (result.t > discard_s) & (norm > 0)
    if keep.sum() < 10:
        raise ValueError(
            f"only {int(keep.sum())} samples after {discard_s:g} s in a {result.t[-1]:g} s run: run longer"
        )
    sigma, error = _line_fit(result.t[keep], np.log(norm[keep]))
    return GrowthRate(sigma, error, int(keep.sum()))


def growth_rate(result: RunResult, *, state: str = "phi_1", discard_s: float = 10.0) -> GrowthRate:
    """Growth rate of the oscillation of one state (see the module docstring)."""
    if result.status is not Status.COMPLETED:
        raise ValueError(
            f"a growth rate needs a completed run, this one ended {result.status.value}: {result.message}"
        )
    t, y = result.t, np.abs(result.state(state))
    inner = np.flatnonzero((y[1:-1] > y[:-2]) & (y[1:-1] >= y[2:])) + 1
    inner = inner[t[inner] > discard_s]
    if len(inner) < 4:
        raise ValueError(
            f"only {len(inner)} peaks of |{state}| after {discard_s:g} s in a {t[-1]:g} s run at "
            f"V = {result.speed_mps:g} m/s (4 needed): run longer or disturb more"
        )
    # Parabola through (k-1, k, k+1): vertex offset and height.
    y0, y1, y2 = y[inner - 1], y[inner], y[inner + 1]
    denominator = y0 - 2 * y1 + y2
    offset = np.where(denominator != 0, 0.5 * (y0 - y2) / np.where(denominator != 0, denominator, 1.0), 0.0)
    heights = y1 - 0.25 * (y0 - y2) * offset
    times = t[inner] + offset * (t[1] - t[0])
    sigma, error = _line_fit(times, np.log(heights))
    return GrowthRate(sigma, error, len(times))


def modal_growth_rate(result: RunResult, *, discard_s: float = 10.0) -> GrowthRate:
    """Growth rate of the mode that dominates the run's end, from the samples of every state.

    The ``modal`` fit: for a small disturbance the sampled states obey x_{k+1} = Phi x_k with
    Phi = exp(A dt) of the linearised motion (to the nonlinear share, ~1e-8 at 1e-4 rad/s).
    Phi is fitted to the samples after ``discard_s`` by least squares on the span of their
    leading singular vectors (exact dynamic mode decomposition: singular values below 1e-10 of
    the largest are dropped), its eigenvalues mu give lambda = log(mu) / dt, and sigma is Re
    lambda of the mode with the largest share of the last sample. Unlike the peaks of one angle,
    this separates the critical mode from other, lightly damped ones that dominate some angles
    for tens of seconds (on an 8-unit chain the critical mode's share of phi_1 is 1/200 of its
    share of the rearmost angle; the peak fit of |phi_1| then put the onset 2 % above V_c).

    ``standard_error_per_s``: half the difference of the fits over the two halves of the window
    (the fit itself has no error model); ``peaks`` counts the samples fitted. Raises ValueError
    (saying what to change) if the run did not complete or leaves fewer than 4 n_states samples.
    """
    if result.status is not Status.COMPLETED:
        raise ValueError(
            f"a growth rate needs a completed run, this one ended {result.status.value}: {result.message}"
        )
    keep = np.flatnonzero(result.t > discard_s)
    n_states = result.x.shape[1]
    if len(keep) < 4 * n_states:
        raise ValueError(
            f"only {len(keep)} samples after {discard_s:g} s in a {result.t[-1]:g} s run "
            f"({4 * n_states} needed): run longer"
        )
    dt = float(result.t[1] - result.t[0])

    def dominant(rows: np.ndarray) -> float:
        x = result.x[rows].T  # (n_states, m)
        u, singular, vh = np.linalg.svd(x[:, :-1], full_matrices=False)
        rank = int(np.sum(singular > 1e-10 * singular[0]))
        u, singular, vh = u[:, :rank], singular[:rank], vh[:rank]
        reduced = (u.T @ x[:, 1:] @ vh.T) / singular
        mu, w = np.linalg.eig(reduced)
        shares = np.abs(np.linalg.solve(w, u.T @ x[:, -1]))
        return float(np.log(mu[int(np.argmax(shares))]).real / dt)

    sigma = dominant(keep)
    half = len(keep) // 2
    spread = abs(dominant(keep[:half]) - dominant(keep[half:])) / 2
    return GrowthRate(sigma, spread, len(keep))


def suitable_method(instability: str, n_units: int) -> str:
    """The growth-rate fit that suits the critical mode (module docstring).

    A divergence has no oscillation to take peaks of; a flutter of a single articulation is read
    from the peaks of |phi_1|; with two or more articulations other lightly damped modes can
    dominate phi_1 for tens of seconds (on a 6-unit chain the peak fit put the onset 5 % above
    V_c), so the fit separates the modes from every state's samples (``modal``).
    """
    if instability == "divergence":
        return "divergence"
    return "oscillation" if n_units <= 2 else "modal"


def kick_state(state_names) -> str:
    """The state an onset search kicks: the first rate state that exists (dphi_1, else r)."""
    return "dphi_1" if "dphi_1" in state_names else "r"


def onset_duration_s(method: str, frequency_rad_s: float, *, discard_s: float = 10.0) -> float:
    """A run length [s] that suits the critical mode: 60 s, or ``discard_s`` + 8 periods of a
    slow flutter (the peak fit needs 4 peaks of |phi_1| after the transient, 2 per period)."""
    if method == "oscillation" and frequency_rad_s > 0:
        return max(60.0, discard_s + 8 * 2 * np.pi / frequency_rad_s)
    return 60.0


@dataclass(frozen=True)
class Onset:
    """The onset speed [m/s], its uncertainty, the sigma(V) samples [(V, sigma)], and how."""

    engine: str
    onset_speed_mps: float
    uncertainty_mps: float
    samples: list[tuple[float, float]] = field(default_factory=list)
    method: str = "oscillation"
    kick_state: str = "dphi_1"
    kick: float = 1e-4
    duration_s: float = 60.0

    def document(self, predicted_speed_mps: float) -> dict:
        """The JSON document of ``combistab onset`` against the predicted V_c [m/s]."""
        return {
            "engine": self.engine,
            "method": self.method,
            "kick": {"state": self.kick_state, "value": self.kick},
            "duration_s": self.duration_s,
            "onset_speed_mps": self.onset_speed_mps,
            "uncertainty_mps": self.uncertainty_mps,
            "predicted_speed_mps": predicted_speed_mps,
            "relative_difference": (self.onset_speed_mps - predicted_speed_mps) / predicted_speed_mps,
            "sigma_samples": [{"speed_mps": v, "sigma_per_s": s} for v, s in self.samples],
        }


def onset_speed(
    engine: Engine,
    guess_mps: float,
    *,
    method: str = "oscillation",
    disturbance: float = 1e-4,
    duration_s: float = 60.0,
    discard_s: float = 10.0,
    xtol_mps: float = 1e-4,
    max_runs: int = 12,
    budget_s: float = float("inf"),
    run_budget_s: float = 300.0,
) -> Onset:
    """Root of sigma(V) near ``guess_mps`` for a kick of ``disturbance`` [rad/s] on the first rate state.

    ``method`` picks the growth-rate fit (module docstring); ``budget_s`` [s] bounds the whole
    search (each run gets at most ``run_budget_s`` of it). Raises SearchTimeout,
    EngineRunFailed or SearchFailed (from ``combistab.engines``) when it ends without a root.
    """
    if method not in METHODS:
        raise ValueError(f"Invalid method {method!r}. Valid methods: {list(METHODS)}")
    for name, value in (("disturbance", disturbance), ("duration_s", duration_s)):
        if isinstance(value, bool) or not isinstance(value, int | float) or not 0 < value < float("inf"):
            raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    if not duration_s > discard_s:
        raise ValueError(
            f"duration_s must exceed discard_s = {discard_s:g} s (the transient), got {duration_s!r}"
        )
    deadline = Deadline(budget_s)
    state = kick_state(engine.state_names)
    initial = np.zeros(len(engine.state_names))
    initial[engine.state_names.index(state)] = disturbance
    samples: list[tuple[float, float]] = []
    errors: dict[float, float] = {}

    def sigmas(speeds: list[float]) -> list[float]:
        """sigma at each of ``speeds``: one batch on an engine that runs cases in parallel (the
        search's budget checked once, before it), else one run after another."""
        if len(speeds) > 1 and not engine.runs_in_parallel:
            return [sigma(speed) for speed in speeds]
        if deadline.spent():
            raise SearchTimeout(
                f"the wall-clock budget of {budget_s:g} s was spent after {len(samples)} runs "
                f"(sigma(V) samples {samples}); raise the budget to search longer"
            )
        # Each run's budget as if they ran one after another, within what the search has left.
        budget = min(run_budget_s * len(speeds), deadline.remaining())
        results = engine.run_many(speeds, [initial] * len(speeds), duration_s, outputs=False, budget_s=budget)
        return [rate_of(speed, result) for speed, result in zip(speeds, results, strict=True)]

    def sigma(speed: float) -> float:
        return sigmas([speed])[0]

    def rate_of(speed: float, result) -> float:
        if result.status is Status.FAILED:
            raise EngineRunFailed(f"the {engine.name} run at V = {speed:.6g} m/s failed: {result.message}")
        if result.status is Status.TIMEOUT:
            raise SearchTimeout(
                f"the {engine.name} run at V = {speed:.6g} m/s timed out ({result.message}); "
                "raise the budget to search longer"
            )
        if result.status is Status.DIVERGED:
            raise SearchFailed(
                f"the {engine.name} run at V = {speed:.6g} m/s from a kick of {disturbance:g} on {state} "
                f"diverged ({result.message}): a smaller kick (--kick) or a shorter run (--duration)"
            )
        try:
            fits = {"oscillation": growth_rate, "divergence": divergence_rate, "modal": modal_growth_rate}
            fit = fits[method]
            rate = fit(result, discard_s=discard_s)
        except ValueError as error:
            raise SearchFailed(f"{method} fit: {error}") from None
        samples.append((speed, rate.sigma_per_s))
        errors[speed] = rate.standard_error_per_s
        return rate.sigma_per_s

    step = 0.01 * guess_mps
    a, b = guess_mps - step, guess_mps + step
    fa, fb = sigmas([a, b])  # independent: in parallel where the engine can
    while fa * fb > 0 and len(samples) < max_runs:
        step *= 2
        if fa > 0:  # unstable at both ends: look lower
            b, fb = a, fa
            a = a - step
            fa = sigma(a)
        else:  # stable at both ends: look higher
            a, fa = b, fb
            b = b + step
            fb = sigma(b)
    if fa * fb > 0:
        raise SearchFailed(
            f"no sign change of the growth rate near {guess_mps:.6g} m/s in {len(samples)} runs "
            f"(sigma(V) samples {samples})"
        )
    # Illinois variant of regula falsi: the bracket shrinks from both sides.
    side = 0
    while abs(b - a) > xtol_mps and len(samples) < max_runs:
        c = b - fb * (b - a) / (fb - fa)
        fc = sigma(c)
        if fc == 0:
            a = b = c
            break
        if fc * fb < 0:
            a, fa = b, fb
            side = 0
        else:
            fa = fa / 2 if side == -1 else fa
            side = -1
        b, fb = c, fc
    root = b if a == b else b - fb * (b - a) / (fb - fa)
    slope = (fb - fa) / (b - a) if a != b else float("nan")
    fit_error = max(errors.get(a, 0.0), errors.get(b, 0.0))
    uncertainty = (fit_error / abs(slope) if slope == slope and slope != 0 else 0.0) + abs(b - a)
    return Onset(
        engine.name, float(root), float(uncertainty), samples, method, state, disturbance, duration_s
    )
