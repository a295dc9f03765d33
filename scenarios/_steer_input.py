"""The steer angle delta(t) of the towing unit's steered axles: one representation for every engine.

A :class:`SteerInput` is a cubic Hermite table on a uniform grid: knots t_k = k h, angles delta_k
[rad] and rates delta'_k [rad/s]; between knots the cubic through both ends' values and slopes,
after the last knot zero (straight ahead; a manoeuvre ends at a knot). The derivation's linear
predictions, the native integrator, Exudyn's user functions and the MuJoCo plug-in's C all
evaluate this same table, so the engines are driven by the same input to rounding, whatever the
manoeuvre. For the closed-form
manoeuvres (:meth:`SteerInput.pulse`, :meth:`SteerInput.sine`) the table's knots carry the exact
values and slopes, and the cubic between them is within h^4 max|delta''''| / 384 of the formula
(6e-11 of the amplitude for a 0.4 Hz sine at the default h = 5 ms).

Sign: delta > 0 turns the steered wheels to the left (towards +y), so that it yaws the vehicle
positively; a steered wheel's slip angle is alpha - delta, with alpha its velocity's angle in its
unit's frame. Its force stays along the unit's y axis (small steer angles: the longitudinal
component S sin(delta), about 1 % of S at 0.15 g, is left out, as the linear models of the
standards do).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

DEFAULT_STEP_S = 0.005
"""Knot spacing [s] of the tables built here: half MuJoCo's default RK4 step, so its stage times
fall on knots."""


@dataclass(frozen=True)
class SteerInput:
    """delta(t) [rad] as a cubic Hermite table (see the module docstring).

    ``name`` says what manoeuvre it is (for reports); ``step_s`` is h [s]; ``angles_rad`` and
    ``rates_rad_per_s`` (n_knots,) the values and slopes at t_k = k h. The last knot's angle and
    rate should be zero (the table ends straight ahead); :meth:`from_knots` checks it.
    """

    name: str
    step_s: float
    angles_rad: np.ndarray
    rates_rad_per_s: np.ndarray

    @classmethod
    def from_knots(cls, name: str, step_s: float, angles_rad, rates_rad_per_s) -> SteerInput:
        """A checked table: finite numbers, h > 0, equal lengths >= 2, the last angle zero."""
        angles = np.array(angles_rad, dtype=float)
        rates = np.array(rates_rad_per_s, dtype=float)
        if not (math.isfinite(step_s) and step_s > 0):
            raise ValueError(f"steer table step must be a finite number > 0 s, got {step_s!r}")
        if angles.ndim != 1 or angles.shape != rates.shape or len(angles) < 2:
            raise ValueError(
                f"steer table needs angles and rates of one equal length >= 2, got {angles.shape}"
            )
        if not (np.all(np.isfinite(angles)) and np.all(np.isfinite(rates))):
            raise ValueError("steer table values must be finite")
        if angles[-1] != 0.0:
            raise ValueError("a steer table must end straight ahead (its last angle 0)")
        angles.setflags(write=False)
        rates.setflags(write=False)
        return cls(name, float(step_s), angles, rates)

    @classmethod
    def pulse(cls, amplitude_rad: float, duration_s: float, *, step_s: float = DEFAULT_STEP_S) -> SteerInput:
        """A half-sine pulse: delta = A sin(pi t / T) for 0 <= t <= T, then 0 (T a whole number of
        knots: ``duration_s`` is rounded to the grid)."""
        n = max(1, round(duration_s / step_s))
        duration = n * step_s
        t = step_s * np.arange(n + 1)
        angles = amplitude_rad * np.sin(np.pi * t / duration)
        rates = amplitude_rad * np.pi / duration * np.cos(np.pi * t / duration)
        # The pulse's end is a kink (slope -A pi / T before it, 0 after): one knot on each side.
        angles[-1] = 0.0  # sin(pi) to rounding; the slope there is the end's kink
        return cls.from_knots(f"pulse {amplitude_rad:g} rad, {duration:g} s", step_s, angles, rates)

    @classmethod
    def sine(cls, amplitude_rad: float, frequency_hz: float, *, step_s: float = DEFAULT_STEP_S) -> SteerInput:
        """One full period of delta = A sin(2 pi f t), then 0 (the period rounded to the grid)."""
        n = max(2, round(1.0 / (frequency_hz * step_s)))
        period = n * step_s
        t = step_s * np.arange(n + 1)
        angles = amplitude_rad * np.sin(2 * np.pi * t / period)
        rates = amplitude_rad * 2 * np.pi / period * np.cos(2 * np.pi * t / period)
        angles[-1] = 0.0
        return cls.from_knots(f"single sine {amplitude_rad:g} rad, {1 / period:g} Hz", step_s, angles, rates)

    def cubic_coefficients(self) -> np.ndarray:
        """(n_knots - 1, 4): the power-basis coefficients c0..c3 [rad] of each interval's cubic,
        delta(k h + s h) = c0 + c1 s + c2 s^2 + c3 s^3 for s in [0, 1] (the Hermite form of
        :meth:`angle` expanded), for evaluators that step interval by interval."""
        h = self.step_s
        a0, a1 = self.angles_rad[:-1], self.angles_rad[1:]
        m0, m1 = h * self.rates_rad_per_s[:-1], h * self.rates_rad_per_s[1:]
        return np.column_stack([a0, m0, -3 * a0 - 2 * m0 + 3 * a1 - m1, 2 * a0 + m0 - 2 * a1 + m1])

    @property
    def duration_s(self) -> float:
        """Time [s] of the last knot; delta = 0 from there on."""
        return self.step_s * (len(self.angles_rad) - 1)

    def angle(self, t):
        """delta(t) [rad] for t [s] (a float or an array; 0 before 0 and after the last knot)."""
        t = np.asarray(t, dtype=float)
        h, n = self.step_s, len(self.angles_rad)
        position = t / h
        k = np.clip(np.floor(position).astype(int), 0, n - 2)
        s = position - k
        a0, a1 = self.angles_rad[k], self.angles_rad[k + 1]
        m0, m1 = self.rates_rad_per_s[k] * h, self.rates_rad_per_s[k + 1] * h
        s2, s3 = s * s, s * s * s
        value = (2 * s3 - 3 * s2 + 1) * a0 + (s3 - 2 * s2 + s) * m0 + (-2 * s3 + 3 * s2) * a1 + (s3 - s2) * m1
        inside = (t >= 0.0) & (t <= self.duration_s)
        out = np.where(inside, value, 0.0)
        return float(out) if out.ndim == 0 else out
