"""The linear model driven by the steer angle: y' = A(V) y + E(V) delta, its exact responses.

The standards' driven measures (rearward amplification, offtracking) as the linear model predicts
them, on the same :class:`~combistab.scenarios.SteerInput` the engines are driven by:

- A(V) is the derivation's linear part (as for the modes and V_c); E(V) = d f / d delta at y = 0,
  from the generated full equations by a complex step in delta (exact to rounding: f is analytic
  in delta).
- Outputs, linear in (y, delta): unit i's yaw rate omega_i = r + dphi_1 + ... + dphi_i and the
  lateral acceleration of a point at x on unit i's centreline (x from the unit's origin: unit 0's
  mass centre, a coupled unit's front hitch), a = v' + V r + sum_(j<i) h_j omega_j' + x omega_i'
  (:mod:`combistab.engines._chain_motion` linearised), with y' = A y + E delta; lateral
  positions Y = Y_0 + sum_(j<i) h_j psi_j + x psi_i, from the pose states psi_0' = r,
  Y_0' = V psi_0 + v appended to y.
- :meth:`SteerModel.response`: exact on the knots of the input's table, because between knots
  delta is a cubic in t: the state extended by (delta, delta', delta'', delta''') is propagated by
  one matrix exponential per knot step (no integrator error).
- :meth:`SteerModel.frequency_response`: the steady-state gains |H(i 2 pi f)| of the outputs.
- :meth:`SteerModel.lane_change`: the steer angle under which the steered axle's lateral
  acceleration follows one sine period of the given frequency and amplitude exactly (ISO 14791's
  path-following single lane change, here by inverting the linear model: delta = (a_target -
  c y) / d, the zero dynamics integrated exactly), tabulated as a SteerInput for every engine.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from combistab.scenarios import SteerInput
from scipy.linalg import expm

from ._derivation import Derivation, derive, vehicle_parameter_vector
from ._lateral_modes import yaw_rate_rows

COMPLEX_STEP = 1e-30
"""Imaginary step in delta for E = Im f(0; delta = i h) / h: no difference is taken, so any h
far below the rounding of f's terms gives E exact to rounding."""

MAX_SETTLE_S = 60.0
"""Longest the tabulated lane-change steer runs on after the target ends, waiting for the zero
dynamics to settle [s]."""


@dataclass(frozen=True)
class SteerResponse:
    """The linear model's response at ``t`` (n_t,) [s], the knots of the input's table and on.

    yaw_rates (n_t, N) [rad/s]; articulation (n_t, N-1) [rad]; cm_lateral_acceleration (n_t, N)
    and axle_lateral_acceleration (n_t, n_axles) [m/s^2]; cm_lateral_position (n_t, N) and
    axle_lateral_position (n_t, n_axles) [m] (Y of the road frame, linear); steer_angle (n_t,).
    """

    t: np.ndarray
    yaw_rates: np.ndarray
    articulation: np.ndarray
    cm_lateral_acceleration: np.ndarray
    axle_lateral_acceleration: np.ndarray
    cm_lateral_position: np.ndarray
    axle_lateral_position: np.ndarray
    steer_angle: np.ndarray


def _point_rows(base, x: float) -> tuple[np.ndarray, np.ndarray]:
    """(row of the lateral acceleration over y' without the V r term, row of Y over z) of the
    point at x on a unit; ``base`` = (the unit origin's rows, its yaw-rate row, its heading row)."""
    rate, position, yaw_row, heading_row = base
    return rate + x * yaw_row, position + x * heading_row


class SteerModel:
    """The linear steered model of ``vehicle`` at ``speed_mps`` (see the module docstring)."""

    def __init__(self, vehicle, speed_mps: float, *, derivation: Derivation | None = None):
        if not (math.isfinite(speed_mps) and speed_mps > 0):
            raise ValueError(f"speed must be a finite number > 0 m/s, got {speed_mps!r}")
        derivation = derivation or derive(vehicle, order=3)
        p = vehicle_parameter_vector(derivation, vehicle)
        self.vehicle, self.speed_mps = vehicle, float(speed_mps)
        n_units = len(vehicle.units)
        n = 2 * n_units
        self.n_units = n_units
        self.a = np.asarray(derivation.truncated.linear(self.speed_mps, p), dtype=float)
        stepped = p.astype(complex)
        stepped[list(derivation.parameters).index("delta")] += 1j * COMPLEX_STEP
        self.e = np.asarray(derivation.full.rhs(np.zeros(n, dtype=complex), self.speed_mps, stepped)).imag
        self.e = self.e / COMPLEX_STEP
        if not (np.all(np.isfinite(self.a)) and np.all(np.isfinite(self.e))):
            raise ValueError(f"the linear model is not finite at V = {speed_mps:g} m/s")
        self._build_outputs()

    # -- outputs -------------------------------------------------------------------------------
    def _build_outputs(self) -> None:
        """Rows over z = (y, psi_0, Y_0): yaw rates W, lateral accelerations (C, D), positions P."""
        n_units, n = self.n_units, 2 * self.n_units
        joints = n_units - 1
        v_row, r_row = joints, joints + 1
        yaw = yaw_rate_rows(n_units)
        heading = np.zeros((n_units, n + 2))  # psi_i = psi_0 + phi_1 + ... + phi_i
        for i in range(n_units):
            heading[i, n] = 1.0
            heading[i, :i] = 1.0
        cm_points, axle_points = [], []  # per point: (row of a over y', row of Y over z)
        lever_rate = np.zeros(n)  # sum_(j<i) h_j omega_j' as a row over y'
        lever_position = np.zeros(n + 2)
        lever_position[n + 1] = 1.0  # Y_0
        lateral_velocity_rate = np.zeros(n)
        lateral_velocity_rate[v_row] = 1.0
        for i, unit in enumerate(self.vehicle.units):
            base = (lever_rate + lateral_velocity_rate, lever_position, yaw[i], heading[i])
            cm_points.append(_point_rows(base, unit.cm_x_m))
            axle_points += [_point_rows(base, axle.x_m) for axle in unit.axles]
            if unit.rear_hitch_x_m is not None:
                lever_rate = lever_rate + unit.rear_hitch_x_m * yaw[i]
                lever_position = lever_position + unit.rear_hitch_x_m * heading[i]
        speed_term = np.zeros(n)
        speed_term[r_row] = self.speed_mps

        def acceleration(points):
            rows = np.array([rate for rate, _ in points])
            c = rows @ self.a + speed_term
            return np.hstack([c, np.zeros((len(points), 2))]), rows @ self.e

        self.yaw_rows = yaw
        self.cm_acceleration = acceleration(cm_points)
        self.axle_acceleration = acceleration(axle_points)
        self.cm_position = np.array([position for _, position in cm_points])
        self.axle_position = np.array([position for _, position in axle_points])
        # the extended system z' = F z + G delta
        f = np.zeros((n + 2, n + 2))
        f[:n, :n] = self.a
        f[n, r_row] = 1.0
        f[n + 1, v_row] = 1.0
        f[n + 1, n] = self.speed_mps
        self.f = f
        self.g = np.concatenate([self.e, [0.0, 0.0]])

    def steered_axle_index(self) -> int:
        """Index, in the axle outputs, of the first steered axle (unit 0's axles come first)."""
        return self.vehicle.steered_axles[0]

    # -- time response ------------------------------------------------------------------------
    def response(
        self, steer: SteerInput | None, duration_s: float, *, step_s: float | None = None
    ) -> SteerResponse:
        """The exact response from rest over ``duration_s`` [s], at the table's knots (every
        ``step_s``, default the table's step; it must divide it when a table is given)."""
        h = steer.step_s if steer is not None else (step_s or 0.005)
        n_steps = int(math.floor(duration_s / h + 1e-9))
        size = len(self.g)
        # w = (z, delta, delta', delta'', delta'''), w' = [[F, G e1], [0, shift]] w
        m = np.zeros((size + 4, size + 4))
        m[:size, :size] = self.f
        m[:size, size] = self.g
        m[size, size + 1] = m[size + 1, size + 2] = m[size + 2, size + 3] = 1.0
        step = expm(m * h)
        transition, forcing = step[:size, :size], step[:size, size:]
        z = np.zeros((n_steps + 1, size))
        angles = np.zeros(n_steps + 1)
        # each interval's cubic c0 + c1 s + c2 s^2 + c3 s^3 (s = tau / h) as delta and its first
        # three derivatives at its start
        derivatives = (
            np.zeros((0, 4))
            if steer is None
            else steer.cubic_coefficients() * np.array([1.0, 1 / h, 2 / h**2, 6 / h**3])
        )
        for k in range(n_steps):
            if k < len(derivatives):
                z[k + 1] = transition @ z[k] + forcing @ derivatives[k]
            else:
                z[k + 1] = transition @ z[k]
        t = h * np.arange(n_steps + 1)
        if steer is not None:
            angles = np.asarray(steer.angle(t), dtype=float)  # at every knot, the last included
        return self._outputs(t, z, angles)

    def _outputs(self, t, z, angles) -> SteerResponse:
        n = 2 * self.n_units
        y = z[:, :n]
        (cm_c, cm_d), (axle_c, axle_d) = self.cm_acceleration, self.axle_acceleration
        return SteerResponse(
            t=t,
            yaw_rates=y @ self.yaw_rows.T,
            articulation=y[:, : self.n_units - 1],
            cm_lateral_acceleration=z @ cm_c.T + np.outer(angles, cm_d),
            axle_lateral_acceleration=z @ axle_c.T + np.outer(angles, axle_d),
            cm_lateral_position=z @ self.cm_position.T,
            axle_lateral_position=z @ self.axle_position.T,
            steer_angle=angles,
        )

    # -- frequency response --------------------------------------------------------------------
    def frequency_response(self, frequencies_hz) -> dict[str, np.ndarray]:
        """Steady-state gains over ``frequencies_hz``: ``steered_axle_acceleration``,
        ``rear_cm_acceleration`` [m/s^2 per rad], ``yaw_rates`` (n_f, N) [1/s], and the ratios
        ``gain_ratio`` (rearmost unit's mass centre over the steered axle) and
        ``yaw_rate_gain_ratio`` (rearmost unit's yaw rate over the towing unit's)."""
        frequencies = np.asarray(frequencies_hz, dtype=float)
        n = 2 * self.n_units
        (cm_c, cm_d), (axle_c, axle_d) = self.cm_acceleration, self.axle_acceleration
        front, rear, yaws = [], [], []
        for f in frequencies:
            x = np.linalg.solve(2j * np.pi * f * np.eye(n) - self.a, self.e)
            front.append(axle_c[self.steered_axle_index(), :n] @ x + axle_d[self.steered_axle_index()])
            rear.append(cm_c[-1, :n] @ x + cm_d[-1])
            yaws.append(self.yaw_rows @ x)
        front, rear, yaws = np.abs(front), np.abs(rear), np.abs(np.array(yaws))
        return {
            "frequency_hz": frequencies,
            "steered_axle_acceleration": front,
            "rear_cm_acceleration": rear,
            "yaw_rates": yaws,
            "gain_ratio": rear / front,
            "yaw_rate_gain_ratio": yaws[:, -1] / yaws[:, 0],
        }

    # -- manoeuvres ----------------------------------------------------------------------------
    def scaled_to_steered_axle(self, steer: SteerInput, peak_mps2: float, duration_s: float) -> SteerInput:
        """``steer`` scaled (linear model) so that the steered axle's largest |lateral
        acceleration| over ``duration_s`` is ``peak_mps2``."""
        response = self.response(steer, duration_s)
        peak = float(np.max(np.abs(response.axle_lateral_acceleration[:, self.steered_axle_index()])))
        if not peak > 0:
            raise ValueError("the steer input does not accelerate the steered axle")
        scale = peak_mps2 / peak
        return SteerInput.from_knots(
            f"{steer.name}, scaled to {peak_mps2:g} m/s^2 at the steered axle",
            steer.step_s,
            steer.angles_rad * scale,
            steer.rates_rad_per_s * scale,
        )

    def lane_change(
        self, frequency_hz: float, acceleration_mps2: float, *, step_s: float = 0.005, settle_tolerance=1e-9
    ) -> SteerInput:
        """The steer angle under which the linear model's steered axle has the lateral
        acceleration a sin(2 pi f t) for one period (a lane change of a / (2 pi f^2) to the left),
        then 0; it runs on until the zero dynamics have settled (|delta| below ``settle_tolerance``
        of its peak, at most :data:`MAX_SETTLE_S` after the period) and ends at 0 there.
        ValueError when the zero dynamics are unstable (the vehicle cannot follow its steered
        axle's path open loop at this speed)."""
        n = 2 * self.n_units
        axle = self.steered_axle_index()
        c, d = self.axle_acceleration[0][axle], self.axle_acceleration[1][axle]
        if abs(d) < 1e-12 * max(1.0, float(np.max(np.abs(c)))):
            raise ValueError("the steered axle's lateral acceleration does not respond to delta at once")
        closed = self.f - np.outer(self.g, c) / d
        growth = np.max(np.linalg.eigvals(closed[:n, :n]).real)
        if growth >= 0:
            raise ValueError(
                f"at V = {self.speed_mps:g} m/s the vehicle following its steered axle's path is unstable "
                f"(zero dynamics growth {growth:.3g} 1/s): no open-loop lane change exists"
            )
        periods = max(2, round(1.0 / (frequency_hz * step_s)))
        omega = 2 * np.pi / (periods * step_s)
        size = len(self.g)
        # w = (z, s, co): target a s, s' = omega co, co' = -omega s
        m = np.zeros((size + 2, size + 2))
        m[:size, :size] = closed
        m[:size, size] = self.g * acceleration_mps2 / d
        m[size, size + 1] = omega
        m[size + 1, size] = -omega
        during = expm(m * step_s)
        after = expm(closed * step_s)
        w = np.zeros(size + 2)
        w[size + 1] = 1.0  # s = sin 0, co = cos 0
        angles, rates = [], []
        limit = periods + int(MAX_SETTLE_S / step_s)
        peak = 0.0
        for k in range(limit + 1):
            z = w[:size]
            target = acceleration_mps2 * w[size] if k < periods else 0.0
            target_rate = acceleration_mps2 * omega * w[size + 1] if k < periods else 0.0
            delta = (target - c @ z) / d
            z_rate = self.f @ z + self.g * delta
            # delta' from d/dt (c z + d delta) = target' (at the period's end: the slope after it)
            angles.append(delta)
            rates.append((target_rate - c @ z_rate) / d)
            peak = max(peak, abs(delta))
            if (
                k > periods
                and abs(delta) < settle_tolerance * peak
                and abs(rates[-1]) * step_s < settle_tolerance * peak
            ):
                break
            if k < periods:
                w = during @ w
            else:
                w = np.concatenate([after @ z, [0.0, 0.0]])
        angles[-1], rates[-1] = 0.0, 0.0
        frequency = 1 / (periods * step_s)
        name = f"lane change {acceleration_mps2:g} m/s^2 at {frequency:g} Hz (linear path following)"
        return SteerInput.from_knots(name, step_s, angles, rates)
