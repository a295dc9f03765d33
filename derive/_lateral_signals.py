"""The standards' measures read off time histories: peak-ratio damping, peak ratios, overshoot.

Applied alike to the linear model's exact responses and to every engine's runs, so that predicted
and measured figures come from the same reading of the same kind of signal.

Peaks are the largest |value| of each half cycle (between sign changes); the sampled maximum is
refined by the parabola through it and its two neighbours, so that a figure does not depend on
where the samples fall (the error of the sampled maximum, (omega dt)^2 / 8 of the amplitude,
6e-5 at 0.4 Hz and 10 ms, becomes O((omega dt)^4)).

Peak-ratio damping follows the PBS tool pbs-assess (``YawD_solve.m``): half-cycle peaks from the
first whose signed value reaches ``threshold`` (pbs-assess's pulse is to the left; ``direction``
-1 reads a pulse to the right the same way); peaks below 5 % of that first one dropped; with six
or more peaks A = mean(A_i / A_(i+2)) and zeta = ln A / sqrt(4 pi^2 + ln^2 A), with fewer
A = mean(A_i / A_(i+1)) and zeta = ln A / sqrt(pi^2 + ln^2 A); a single peak gives 1 (pbs-assess's
value: nothing oscillates). The sign matters: a small swing to the other side before the main
response, if it reached the threshold in |value|, would become A_1 and keep a long tail of small
peaks (the A-double's dolly: 0.136 instead of 0.070).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

PBS_YAW_RATE_THRESHOLD_RAD_S = math.radians(0.25)
"""pbs-assess's threshold for the first counted yaw-rate peak, 0.25 deg/s [rad/s]."""

DROP_FRACTION = 0.05
"""Peaks below this fraction of the first counted one are dropped (the PBS rule's 5 %)."""


def _refined(t: np.ndarray, x: np.ndarray, k: int) -> tuple[float, float]:
    """(time, value) of the extremum at sample k, refined by the parabola through k-1, k, k+1."""
    if 0 < k < len(x) - 1:
        left, mid, right = x[k - 1], x[k], x[k + 1]
        curvature = left - 2 * mid + right
        if curvature != 0:
            offset = 0.5 * (left - right) / curvature
            if abs(offset) <= 1:
                dt = t[k + 1] - t[k]
                return float(t[k] + offset * dt), float(mid - 0.25 * (left - right) * offset)
    return float(t[k]), float(x[k])


def half_cycle_peaks(t, signal) -> list[tuple[float, float]]:
    """(time [s], signed value) of the largest |value| in every half cycle of ``signal``."""
    t, x = np.asarray(t, dtype=float), np.asarray(signal, dtype=float)
    if len(x) == 0:
        return []
    signs = np.sign(x)
    changes = np.flatnonzero((signs[:-1] * signs[1:] < 0) | (signs[:-1] == 0)) + 1
    bounds = np.concatenate([[0], changes, [len(x)]])
    peaks = []
    for start, stop in zip(bounds[:-1], bounds[1:], strict=True):
        if stop <= start:
            continue
        k = start + int(np.argmax(np.abs(x[start:stop])))
        if x[k] != 0:
            peaks.append(_refined(t, x, k))
    return peaks


@dataclass(frozen=True)
class PeakRatioDamping:
    """The PBS peak-ratio damping of one signal: ``damping_ratio``, the counted ``peaks``
    ((t [s], value) pairs) and the ``rule`` used ("A_i/A_i+2" or "A_i/A_i+1", "single peak")."""

    damping_ratio: float
    peaks: tuple[tuple[float, float], ...]
    rule: str

    def document(self) -> dict:
        return {
            "damping_ratio": self.damping_ratio,
            "rule": self.rule,
            "peaks": [{"t_s": t, "value": value} for t, value in self.peaks],
        }


def peak_ratio_damping(t, signal, *, threshold: float, direction: float = 1.0) -> PeakRatioDamping:
    """The PBS peak-ratio damping of ``signal`` (see the module docstring): counted from the first
    peak with ``direction * value >= threshold`` (``direction`` +1 for a pulse to the left, -1 to
    the right); ValueError when no peak reaches it."""
    peaks = half_cycle_peaks(t, signal)
    side = 1.0 if direction >= 0 else -1.0
    first = next((i for i, (_, value) in enumerate(peaks) if side * value >= threshold), None)
    if first is None:
        raise ValueError(f"no half-cycle peak reaches the threshold {threshold:g}: the signal is too small")
    reference = abs(peaks[first][1])
    counted = tuple(p for p in peaks[first:] if abs(p[1]) >= DROP_FRACTION * reference)
    values = np.abs([value for _, value in counted])
    if len(values) == 1:
        return PeakRatioDamping(1.0, counted, "single peak")
    if len(values) >= 6:
        ratio = float(np.mean(values[:-2] / values[2:]))
        log = math.log(ratio)
        return PeakRatioDamping(log / math.sqrt(4 * math.pi**2 + log**2), counted, "A_i/A_i+2")
    ratio = float(np.mean(values[:-1] / values[1:]))
    log = math.log(ratio)
    return PeakRatioDamping(log / math.sqrt(math.pi**2 + log**2), counted, "A_i/A_i+1")


def peak_magnitude(t, signal) -> float:
    """The largest |value| of ``signal``, refined between samples (module docstring)."""
    x = np.asarray(signal, dtype=float)
    if len(x) == 0:
        raise ValueError("an empty signal has no peak")
    k = int(np.argmax(np.abs(x)))
    return abs(_refined(np.asarray(t, dtype=float), x, k)[1])


def peak_ratio(t, numerator, denominator) -> float:
    """max |numerator| / max |denominator| (each refined between samples)."""
    return peak_magnitude(t, numerator) / peak_magnitude(t, denominator)


def overshoot(path_y, final_y: float) -> float:
    """How far [m] ``path_y`` (a lateral position history) goes beyond ``final_y`` on the side it
    moved to (negative: it never reaches it)."""
    y = np.asarray(path_y, dtype=float)
    if final_y >= y[0]:
        return float(np.max(y) - final_y)
    return float(final_y - np.min(y))
