"""Simulated onset speed: the forward speed where small disturbances stop decaying.

The growth rate sigma(V) of a small disturbance comes from the time history of the first
articulation angle: its peaks (local maxima of |phi_1|, refined by a parabola through the three
samples around each) after the first transient (the first ``discard_s`` seconds) are fitted by
least squares, log|peak| = log a + sigma t. The onset speed is the root of sigma(V), bracketed
around a starting guess (the predicted V_c) and refined by secant steps (the Illinois variant of
regula falsi, so the bracket shrinks from both sides); its uncertainty is the fit's standard
error of sigma divided by d sigma / dV, plus the final bracket width.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ._engine import Engine, RunResult, Status


@dataclass(frozen=True)
class GrowthRate:
    """sigma [1/s] with its standard error, from ``peaks`` peaks."""

    sigma_per_s: float
    standard_error_per_s: float
    peaks: int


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
        raise ValueError(f"only {len(inner)} peaks after {discard_s} s: run longer or disturb more")
    # Parabola through (k-1, k, k+1): vertex offset and height.
    y0, y1, y2 = y[inner - 1], y[inner], y[inner + 1]
    denominator = y0 - 2 * y1 + y2
    offset = np.where(denominator != 0, 0.5 * (y0 - y2) / np.where(denominator != 0, denominator, 1.0), 0.0)
    heights = y1 - 0.25 * (y0 - y2) * offset
    times = t[inner] + offset * (t[1] - t[0])
    design = np.column_stack([np.ones_like(times), times])
    coefficients, residuals, _, _ = np.linalg.lstsq(design, np.log(heights), rcond=None)
    dof = max(1, len(times) - 2)
    variance = (residuals[0] / dof if len(residuals) else 0.0) * np.linalg.inv(design.T @ design)[1, 1]
    return GrowthRate(float(coefficients[1]), float(np.sqrt(max(variance, 0.0))), len(times))


@dataclass(frozen=True)
class Onset:
    """The onset speed [m/s], its uncertainty, and the sigma(V) samples [(V, sigma)]."""

    engine: str
    onset_speed_mps: float
    uncertainty_mps: float
    samples: list[tuple[float, float]] = field(default_factory=list)

    def document(self, predicted_speed_mps: float) -> dict:
        """The JSON document of ``combistab onset`` against the predicted V_c [m/s]."""
        return {
            "engine": self.engine,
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
    disturbance: float = 1e-4,
    duration_s: float = 60.0,
    xtol_mps: float = 1e-4,
    max_runs: int = 12,
) -> Onset:
    """Root of sigma(V) near ``guess_mps`` for an articulation-rate kick of ``disturbance`` rad/s."""
    initial = np.zeros(len(engine.state_names))
    initial[engine.state_names.index("dphi_1")] = disturbance
    samples: list[tuple[float, float]] = []
    errors: dict[float, float] = {}

    def sigma(speed: float) -> float:
        result = engine.run(speed, initial, duration_s, outputs=False)
        rate = growth_rate(result)
        samples.append((speed, rate.sigma_per_s))
        errors[speed] = rate.standard_error_per_s
        return rate.sigma_per_s

    step = 0.01 * guess_mps
    a, b = guess_mps - step, guess_mps + step
    fa, fb = sigma(a), sigma(b)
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
        raise ValueError(f"no sign change of the growth rate near {guess_mps} m/s in {len(samples)} runs")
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
    return Onset(engine.name, float(root), float(uncertainty), samples)
