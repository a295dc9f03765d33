"""The lateral modes of the straight-line motion at one speed: damping, frequency, shape per unit.

The yaw-damping side of ISO 14791 / performance-based standards as the linear model predicts it:
every oscillatory mode of A(V) (one per complex pair lambda = sigma +- i omega_d) with

- its damped frequency f = omega_d / (2 pi) [Hz] and damping ratio zeta = -sigma / |lambda|
  (the fraction of critical damping; zero at the zero-damping speed, V_c, negative above);
- its shape: each unit's yaw-rate amplitude in the mode (unit i's absolute yaw rate is
  omega_i = r + dphi_1 + ... + dphi_i), as magnitude relative to the largest and phase [deg]
  relative to it.

Modes come least damped first, so ``modes[0].damping_ratio`` is the vehicle's damping ratio.
The measured (peak-ratio) damping of the standards comes from a pulse steer, which this module
does not simulate: with several close modes (an A-double has three near 0.4 Hz) the two can
differ by a third.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._derivation import derive, vehicle_parameter_vector
from ._linear_stability import DEFAULT_SPEED_RANGE_MPS, Linear, critical_speed
from ._predictions import TruncatedSystem


@dataclass(frozen=True)
class LateralMode:
    """One oscillatory mode (see the module docstring); ``shape`` per unit, towing unit first:
    (relative magnitude, phase [deg]) of its yaw rate."""

    eigenvalue: complex
    frequency_hz: float
    damping_ratio: float
    shape: tuple[tuple[float, float], ...]

    def document(self, unit_names: list[str]) -> dict:
        """JSON-ready: ``frequency_hz``, ``damping_ratio``, ``eigenvalue`` [re, im] [1/s], ``shape``
        (per unit: ``unit``, ``yaw_rate_magnitude`` (largest 1), ``phase_deg``)."""
        return {
            "frequency_hz": self.frequency_hz,
            "damping_ratio": self.damping_ratio,
            "eigenvalue": [self.eigenvalue.real, self.eigenvalue.imag],
            "shape": [
                {"unit": name, "yaw_rate_magnitude": magnitude, "phase_deg": phase}
                for name, (magnitude, phase) in zip(unit_names, self.shape, strict=True)
            ],
        }


def yaw_rate_rows(n_units: int) -> np.ndarray:
    """(n_units, 2 n_units): unit i's yaw rate omega_i = r + dphi_1 + ... + dphi_i from the state
    y = (phi_1..phi_{N-1}, v, r, dphi_1..dphi_{N-1})."""
    rows = np.zeros((n_units, 2 * n_units))
    for i in range(n_units):
        rows[i, n_units] = 1.0  # r
        rows[i, n_units + 1 : n_units + 1 + i] = 1.0  # dphi_1..dphi_i
    return rows


def lateral_modes(matrix: np.ndarray, n_units: int) -> list[LateralMode]:
    """The oscillatory modes of the linear equations y' = A y, ``matrix`` A (2N, 2N), least damped first.

    Real eigenvalues (non-oscillatory modes, e.g. the lateral-velocity lag) have no frequency or
    damping ratio in the standards' sense and are left out.
    """
    eigenvalues, vectors = np.linalg.eig(np.asarray(matrix, dtype=float))
    rows = yaw_rate_rows(n_units)
    scale = max(1.0, float(np.max(np.abs(eigenvalues))))
    modes = []
    for k, value in enumerate(eigenvalues):
        # One of each conjugate pair; a pair split off the real axis by rounding is no mode.
        if value.imag <= 1e-9 * scale:
            continue
        yaw = rows @ vectors[:, k]
        largest = int(np.argmax(np.abs(yaw)))
        relative = yaw / yaw[largest]
        relative[largest] = 1.0  # exactly (z / z may round to 1 - 1e-16)
        shape = tuple((float(abs(z)), float(math.degrees(np.angle(z)))) for z in relative)
        modes.append(
            LateralMode(
                eigenvalue=complex(value),
                frequency_hz=float(value.imag / (2 * math.pi)),
                damping_ratio=float(-value.real / abs(value)),
                shape=shape,
            )
        )
    return sorted(modes, key=lambda mode: (mode.damping_ratio, mode.frequency_hz))


@dataclass(frozen=True)
class ModalAnalysis:
    """The lateral modes of one vehicle at ``speed_mps`` [m/s] (least damped first) and its
    zero-damping speed, V_c [m/s] (None when no flutter is predicted in the searched range)."""

    speed_mps: float
    modes: tuple[LateralMode, ...]
    zero_damping_speed_mps: float | None

    @property
    def damping_ratio_min(self) -> float | None:
        """The least damping ratio of any oscillatory mode (None without one)."""
        return self.modes[0].damping_ratio if self.modes else None


def modal_analysis(linear: Linear, speed_mps: float, n_units: int, zero_damping_speed_mps) -> ModalAnalysis:
    """:class:`ModalAnalysis` of A(``speed_mps``) from ``linear`` (V -> A(V))."""
    if not (math.isfinite(speed_mps) and speed_mps > 0):
        raise ValueError(f"speed must be a finite number > 0 m/s, got {speed_mps!r}")
    matrix = linear(speed_mps)
    if not np.all(np.isfinite(matrix)):
        raise ValueError(f"A(V) is not finite at V = {speed_mps:g} m/s: no modes there")
    modes = tuple(lateral_modes(matrix, n_units))
    return ModalAnalysis(float(speed_mps), modes, zero_damping_speed_mps)


def vehicle_modal_analysis(
    vehicle, speed_mps: float, *, speed_range_mps=DEFAULT_SPEED_RANGE_MPS
) -> ModalAnalysis:
    """:class:`ModalAnalysis` of ``vehicle`` at ``speed_mps`` from its derived linear equations A(V)
    (order 3's, through the derivation cache), the zero-damping speed searched over
    ``speed_range_mps`` (a divergence there, or none, gives None)."""
    derivation = derive(vehicle, order=3)
    system = TruncatedSystem(derivation, vehicle_parameter_vector(derivation, vehicle))
    critical = critical_speed(system.linear, speed_range_mps=speed_range_mps)
    zero_damping = critical.speed_mps if critical.instability == "flutter" else None
    return modal_analysis(system.linear, speed_mps, len(vehicle.units), zero_damping)


def least_damping_ratios(vehicle, speeds_mps) -> np.ndarray:
    """(n_speeds,): the least damping ratio of any oscillatory mode of A(V) at each speed [m/s]
    (NaN where A(V) has no complex pair), for curves over speed."""
    derivation = derive(vehicle, order=3)
    system = TruncatedSystem(derivation, vehicle_parameter_vector(derivation, vehicle))
    out = []
    for speed in np.asarray(speeds_mps, dtype=float):
        modes = lateral_modes(system.linear(float(speed)), len(vehicle.units))
        out.append(modes[0].damping_ratio if modes else np.nan)
    return np.array(out)
