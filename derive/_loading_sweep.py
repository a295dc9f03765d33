"""Two parameters: the stability boundary V_c(d) over a loading key d, and the generalized-Hopf
point d_0 where K3 changes sign (the Hopf bifurcation turns from sub- to supercritical).

d is any numeric key of the vehicle file (e.g. ``units[3].cm_x_m``, which moves the second
semitrailer's mass centre, so d2 = cm_x_m - axle x changes with it); static loads and tyre
parameters follow from the file at every d. Near d_0 the normal form unfolds as eqns (9)-(10)
of the paper: r' = nu1 r + nu2 r^3 + K5 r^5 with nu1 = (d sigma / dV)(V - V_c(d)) and
nu2 = (dK3/dd)(d - d_0).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from combistab.scenarios import load_vehicle
from scipy.optimize import brentq

from ._derivation import Derivation, derive
from ._linear_stability import DEFAULT_SPEED_RANGE_MPS
from ._predictions import HopfPrediction, predict

MODE_SWITCH_RELATIVE = 0.05
"""Relative frequency jump between neighbouring sweep points that marks a change of critical mode."""


@dataclass(frozen=True)
class SweepPoint:
    """The prediction at one value of the loading key."""

    value: float
    prediction: HopfPrediction


@dataclass(frozen=True)
class GeneralizedHopf:
    """The generalized-Hopf point: K3(d_0) = 0 at V_c(d_0); dK3/dd for nu2; K5 there."""

    key: str
    value: float
    critical_speed_mps: float
    dK3_dd: float
    K5: float | None


class LoadingSweep:
    """Predictions of one vehicle file as one numeric key varies (one derivation for all)."""

    def __init__(
        self,
        path: str | Path,
        key: str,
        *,
        order: int = 3,
        speed_range_mps: tuple[float, float] = DEFAULT_SPEED_RANGE_MPS,
        cache_dir: Path | None = None,
    ):
        self.path = path
        self.key = key
        self.order = order
        self.speed_range_mps = speed_range_mps
        self.derivation: Derivation = derive(load_vehicle(path), order=order, cache_dir=cache_dir)

    def at(self, value: float) -> HopfPrediction:
        """The prediction with the key set to ``value``."""
        vehicle = load_vehicle(self.path, overrides={self.key: float(value)})
        return predict(
            vehicle, order=self.order, speed_range_mps=self.speed_range_mps, derivation=self.derivation
        )

    def sweep(self, values) -> list[SweepPoint]:
        return [SweepPoint(float(v), self.at(v)) for v in values]

    def _k3(self, value: float) -> float:
        nf = self.at(value).normal_form
        if nf is None:
            raise ValueError(f"no Hopf point at {self.key} = {value}")
        return nf.K3

    def generalized_hopf(self, points: list[SweepPoint]) -> GeneralizedHopf | None:
        """d_0 from the first sign change of K3 between sweep points (Brent, 1e-10 in d).

        A sign change across which another mode becomes critical (the frequency jumps by more
        than :data:`MODE_SWITCH_RELATIVE`) is a kink of the boundary, not a zero of K3: skipped.
        """
        usable = [p for p in points if p.prediction.normal_form is not None]
        for left, right in zip(usable, usable[1:], strict=False):
            k_left, k_right = left.prediction.normal_form.K3, right.prediction.normal_form.K3
            w_left, w_right = (
                left.prediction.critical.frequency_rad_s,
                right.prediction.critical.frequency_rad_s,
            )
            if abs(w_left - w_right) > MODE_SWITCH_RELATIVE * max(w_left, w_right):
                continue
            if k_left == 0 or k_left * k_right < 0:
                d0 = left.value if k_left == 0 else brentq(self._k3, left.value, right.value, xtol=1e-10)
                h = 1e-4 * max(1.0, abs(d0))
                slope = (self._k3(d0 + h) - self._k3(d0 - h)) / (2 * h)
                at = self.at(d0)
                return GeneralizedHopf(
                    self.key, float(d0), at.critical.speed_mps, float(slope), at.normal_form.K5
                )
        return None


def parse_sweep(text: str) -> tuple[str, np.ndarray]:
    """``"KEY=START:STOP:N"`` -> (key, N values from START to STOP)."""
    from combistab.scenarios import InvalidInputError

    try:
        key, span = text.split("=", 1)
        start, stop, count = span.split(":")
        values = np.linspace(float(start), float(stop), int(count))
    except ValueError:
        raise InvalidInputError(
            f"--sweep {text}: expected KEY=START:STOP:N, e.g. units[3].cm_x_m=-7.9:-4.9:31"
        ) from None
    if int(count) < 2:
        raise InvalidInputError(f"--sweep {text}: N must be at least 2")
    return key, values
