"""Validity flags: whether a result stays inside the range where the vehicle model holds.

A result can be a correct solution of the equations and still say nothing about the vehicle,
because the equations stop describing it. Three limits are checked:

- **Articulation** ``max |phi_i|`` <= :data:`ARTICULATION_LIMIT_RAD` (30 degrees), a limit of
  the planar, small-roll model: it has no roll and no load transfer (static wheel loads), a
  pinned hitch with no articulation stop and straight-ahead steering, and its truncated forms
  (``truncated``, ``truncated5``, the normal form) are Taylor expansions about phi = 0, where at
  30 degrees sin phi already differs from phi by 4.5 %. A sway cycle of that amplitude at
  highway speed means lateral accelerations at which real trailers roll and unload wheels, which
  the model cannot describe. Past the limit a result is a property of the equations, not of the
  vehicle (the chosen angle is a judgement; pass another to :meth:`ModelLimits.of`).
- **Slip** ``max K |tan alpha|`` <= 1 over every wheel, K = pi C / (4 mu Q): beyond it the
  Schallamach-Turner law of eqn (1) has left its adhesion range (see
  :mod:`._schallamach_turner`; the continuation beyond it is this project's, not the paper's),
  and the wheel is sliding.
- **Drive force** ``max |F_drive|`` <= sum of mu Q over the wheels of the towing unit. The
  vehicle format has no "driven" key, so every axle of the towing unit is counted as driven:
  the most generous bound (a real tractor drives one or two of its axles), so that a raised flag
  is certain: no set of driven axles could transmit that force at the wheels' friction.

A flag is None when it could not be checked (e.g. a run without tyre outputs, or an amplitude
from the normal form or AUTO, which has no slip or drive force: :func:`amplitude_validity`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from combistab.scenarios._wheels import lumped_wheels

ARTICULATION_LIMIT_RAD = math.radians(30.0)
"""The largest articulation angle [rad] (30 degrees) inside the model's range (module docstring)."""

SLIP_LIMIT = 1.0
"""K |tan alpha| at which eqn (1)'s adhesion range ends (full sliding of the contact patch)."""


@dataclass(frozen=True)
class ModelLimits:
    """The limits of one vehicle: K per lumped wheel (in the engines' tyre order) and the drive
    force bound [N] (sum of mu Q over the towing unit's wheels)."""

    articulation_limit_rad: float
    slip_ratio_per_tan: np.ndarray
    drive_force_limit_N: float

    @classmethod
    def of(cls, vehicle, *, articulation_limit_rad: float = ARTICULATION_LIMIT_RAD) -> ModelLimits:
        """The limits of a :class:`~combistab.scenarios.Vehicle` (wheels by ``lumped_wheels``)."""
        wheels = lumped_wheels(vehicle)
        ratios = np.array([w.K for w in wheels], dtype=float)
        ratios.setflags(write=False)
        drive = float(sum(w.mu * w.load_N for w in wheels if w.unit_index == 0))
        return cls(float(articulation_limit_rad), ratios, drive)


@dataclass(frozen=True)
class Validity:
    """The flags of one result (module docstring); None: not checked.

    articulation_limit_rad, max_articulation_rad [rad]; articulation_ok; max_slip_ratio
    (max K |tan alpha|) and slip_saturated (> 1); drive_force_limit_N, max_drive_force_N [N]
    and drive_force_ok.
    """

    articulation_limit_rad: float
    max_articulation_rad: float | None
    articulation_ok: bool | None
    max_slip_ratio: float | None = None
    slip_saturated: bool | None = None
    drive_force_limit_N: float | None = None
    max_drive_force_N: float | None = None
    drive_force_ok: bool | None = None

    @classmethod
    def from_maxima(
        cls,
        articulation_limit_rad: float,
        max_articulation_rad: float | None,
        *,
        max_slip_ratio: float | None = None,
        drive_force_limit_N: float | None = None,
        max_drive_force_N: float | None = None,
    ) -> Validity:
        """The flags of the largest articulation [rad], K |tan alpha| and drive force [N] of a
        result against their limits; a maximum (or limit) that is None leaves its flag unchecked."""
        return cls(
            articulation_limit_rad=articulation_limit_rad,
            max_articulation_rad=max_articulation_rad,
            articulation_ok=None
            if max_articulation_rad is None
            else max_articulation_rad <= articulation_limit_rad,
            max_slip_ratio=max_slip_ratio,
            slip_saturated=None if max_slip_ratio is None else max_slip_ratio > SLIP_LIMIT,
            drive_force_limit_N=drive_force_limit_N,
            max_drive_force_N=max_drive_force_N,
            drive_force_ok=None
            if max_drive_force_N is None or drive_force_limit_N is None
            else max_drive_force_N <= drive_force_limit_N,
        )

    @classmethod
    def from_document(cls, document: dict[str, Any]) -> Validity:
        """The flags of a stored :meth:`document` (``within_range`` is derived, not read)."""
        return cls(**{k: document.get(k) for k in cls.__dataclass_fields__})

    @property
    def within_range(self) -> bool | None:
        """No flag raised: True; a flag raised: False; nothing could be checked (e.g. a run
        without samples): None, never a pass. Flags that were not checked do not count."""
        if self.not_checked_all:
            return None
        return (
            self.articulation_ok is not False
            and self.slip_saturated is not True
            and self.drive_force_ok is not False
        )

    @property
    def not_checked_all(self) -> bool:
        """Whether no limit at all could be checked."""
        return len(self.not_checked) == 3

    @property
    def not_checked(self) -> list[str]:
        """The names of the limits that could not be checked."""
        names = {
            "articulation": self.articulation_ok,
            "slip": self.slip_saturated,
            "drive force": self.drive_force_ok,
        }
        return [name for name, flag in names.items() if flag is None]

    def problems(self) -> list[str]:
        """One phrase per raised flag, e.g. ``"articulation 0.62 rad > 0.524 rad"``."""
        found = []
        if self.articulation_ok is False:
            found.append(
                f"articulation {self.max_articulation_rad:.3g} rad > {self.articulation_limit_rad:.3g} rad"
                f" ({math.degrees(self.articulation_limit_rad):.0f} deg)"
            )
        if self.slip_saturated:
            found.append(f"tyre slip past saturation (K |tan alpha| = {self.max_slip_ratio:.3g} > 1)")
        if self.drive_force_ok is False:
            found.append(
                f"drive force {self.max_drive_force_N / 1000:.4g} kN > "
                f"{self.drive_force_limit_N / 1000:.4g} kN "
                "(mu Q of every towing-unit wheel)"
            )
        return found

    def text(self) -> str:
        """``"outside the model's range: ..."``, or "" when no flag is raised."""
        problems = self.problems()
        return "outside the model's range: " + "; ".join(problems) if problems else ""

    def document(self) -> dict[str, Any]:
        """JSON-ready (the CLI and batch contract): every field, plus ``within_range``."""
        return asdict(self) | {"within_range": self.within_range}


def _maximum(values: np.ndarray) -> float | None:
    values = np.abs(np.asarray(values, dtype=float))
    return float(np.max(values)) if values.size else None


def run_validity(limits: ModelLimits, x, slip_angle, drive_force, *, n_articulations: int) -> Validity:
    """The flags of a time history: the maxima over every sample.

    x : (n_t, n_states), articulations first (the common state order); slip_angle :
    (n_t, n_tyres) [rad] or (0, n_tyres) without outputs; drive_force : (n_t,) [N] or (0,).
    A non-finite sample (a diverged run's last one) counts as beyond every limit.
    """
    x = np.asarray(x, dtype=float)
    articulation = _maximum(np.nan_to_num(x[:, :n_articulations], nan=np.inf))
    slip = np.asarray(slip_angle, dtype=float)
    ratio = None
    if slip.size and slip.shape[1:] == limits.slip_ratio_per_tan.shape:
        ratio = _maximum(np.nan_to_num(np.tan(slip) * limits.slip_ratio_per_tan, nan=np.inf))
    drive = _maximum(np.nan_to_num(np.asarray(drive_force, dtype=float), nan=np.inf))
    return Validity.from_maxima(
        limits.articulation_limit_rad,
        articulation,
        max_slip_ratio=ratio,
        drive_force_limit_N=limits.drive_force_limit_N,
        max_drive_force_N=drive,
    )


def amplitude_validity(amplitudes_rad, *, limit_rad: float = ARTICULATION_LIMIT_RAD) -> Validity:
    """The flags of a limit cycle known by its articulation amplitudes only (AUTO, the normal
    form): slip and drive force are not checked (None)."""
    # An undefined amplitude (NaN) counts as beyond the limit, as a non-finite sample of a run does.
    values = [math.inf if math.isnan(float(a)) else abs(float(a)) for a in amplitudes_rad if a is not None]
    largest = max(values) if values else None
    return Validity.from_maxima(limit_rad, largest)


def prediction_validity(prediction, *, limit_rad: float = ARTICULATION_LIMIT_RAD) -> dict[str, Any] | None:
    """The normal form's cycles against the articulation limit, for a
    :class:`~combistab.derive.HopfPrediction` (None without a normal form).

    ``speed_at_limit_mps``: where the predicted branch reaches the limit, at the radius
    r_L = limit / (2 max |q_i|), from its equation nu1(V) + K3 r_L^2 + K5 r_L^4 = 0 (K5 = 0 at
    order 3); past a fold (``beyond_fold``: r_L above the fold radius) that point is on the
    branch's other side. None for a degenerate point; a value <= 0 means that the branch stays
    inside the limit at every positive speed. ``fold``: the flags of the order-5 fold's
    amplitudes. Slip and drive force are not checked (None): the normal form gives amplitudes only.
    """
    nf = prediction.normal_form
    if nf is None or not prediction.articulation_indices:
        return None
    largest_q = max(abs(nf.q[i]) for i in prediction.articulation_indices)
    radius = limit_rad / (2 * largest_q)
    k5 = nf.K5 if prediction.order >= 5 and nf.K5 is not None else 0.0
    fold = prediction.fold
    beyond_fold = bool(fold is not None and radius**2 > -nf.K3 / (2 * k5))
    slope = prediction.critical.growth_slope_per_m
    at_limit = None
    if prediction.kind != "degenerate" and slope:
        nu = -(nf.K3 * radius**2 + k5 * radius**4)
        at_limit = float(prediction.critical.speed_mps + nu / slope)
    return {
        "articulation_limit_rad": limit_rad,
        "speed_at_limit_mps": at_limit,
        "beyond_fold": beyond_fold,
        "fold": None
        if fold is None
        else amplitude_validity(fold[1].values(), limit_rad=limit_rad).document(),
        "slip_saturated": None,
        "drive_force_ok": None,
        "not_checked": "slip and drive force (the normal form gives amplitudes only)",
    }


def prediction_validity_lines(validity: dict[str, Any] | None) -> list[str]:
    """The text of :func:`prediction_validity`: where the predicted cycles leave the model's range."""
    if validity is None:
        return []
    limit = validity["articulation_limit_rad"]
    lines = []
    speed = validity["speed_at_limit_mps"]
    if speed is not None and speed > 0:
        side = " (past the fold)" if validity["beyond_fold"] else ""
        lines.append(
            f"  the predicted cycles reach the articulation limit {limit:.4g} rad "
            f"({math.degrees(limit):.0f} deg) "
            f"at V = {speed:.4f} m/s{side}: beyond it they are outside the model's range"
        )
    fold = validity["fold"]
    if fold is not None and fold["articulation_ok"] is False:
        lines.append(
            "  fold of cycles: outside the model's range: articulation "
            f"{fold['max_articulation_rad']:.3g} rad "
            f"> {limit:.3g} rad"
        )
    return lines


def branch_problems(summary: dict[str, Any]) -> list[str]:
    """One phrase per limit that a continued branch's cycles break, from its summary
    (``ContinuationResult.validity()``, or that stored document): the text of ``cycles`` and of
    the report alike."""
    found = []
    limit = summary["articulation_limit_rad"]
    if summary.get("points_beyond_limit"):
        found.append(
            f"articulation amplitude > {limit:.4g} rad ({math.degrees(limit):.0f} deg) on "
            f"{summary['points_beyond_limit']} (up to {summary['max_articulation_rad']:.4g} rad)"
        )
    if summary.get("slip_saturated"):
        found.append(f"tyre slip past saturation (K |tan alpha| up to {summary['max_slip_ratio']:.3g})")
    if summary.get("drive_force_ok") is False:
        found.append(
            f"drive force up to {summary['max_drive_force_N'] / 1000:.4g} kN > "
            f"{summary['drive_force_limit_N'] / 1000:.4g} kN"
        )
    return found


def combined_validity(validities) -> Validity | None:
    """One :class:`Validity` for many results (e.g. the points of a cycle branch): the maxima of
    each quantity; a quantity missing (None) on any result is not checked on the whole."""
    validities = list(validities)
    if not validities:
        return None

    def largest(name: str) -> float | None:
        values = [getattr(v, name) for v in validities]
        return None if any(x is None for x in values) else max(values)

    first = validities[0]
    articulation, ratio, drive = (
        largest("max_articulation_rad"),
        largest("max_slip_ratio"),
        largest("max_drive_force_N"),
    )
    return Validity.from_maxima(
        first.articulation_limit_rad,
        articulation,
        max_slip_ratio=ratio,
        drive_force_limit_N=first.drive_force_limit_N,
        max_drive_force_N=drive,
    )
