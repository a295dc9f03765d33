"""The lateral measures of ISO 14791 / PBS at one speed: predicted by the linear model, measured in
every lateral engine, one document.

Manoeuvres (:class:`Manoeuvres`; the standards' figures where they are public,
``shared/lateral-measures.md``):

- yaw damping: a half-sine pulse steer of ``pulse_duration_s``, scaled so that the linear model's
  steered axle peaks at ``pulse_peak_mps2`` (pbs-assess accepts 0.19-0.21 g there); the PBS
  peak-ratio rule (:func:`combistab.derive.peak_ratio_damping`) on each unit's yaw rate, the
  minimum over units, and the same on the articulation angles (shown, not in the minimum);
- rearward amplification: one period of a sine steer at ``sine_frequency_hz`` scaled to
  ``sine_peak_mps2`` at the steered axle; max |a_y| of the rearmost unit's mass centre over max
  |a_y| of the steered axle (PBS weights roll-coupled units' mass centres by m h; a model without
  roll has no h, so the rearmost unit's own mass centre is used), and the yaw-rate variant
  (rearmost unit's over the towing unit's); beside it the steady-state gain ratio over 0.1-1 Hz;
- high-speed transient offtracking: the path-following lane change of ``lane_change_peak_mps2``
  at ``lane_change_frequency_hz`` (:meth:`combistab.derive.SteerModel.lane_change`); how far the
  last axle's path goes beyond the steered axle's final lateral position. The engines follow the
  path open loop (the linear model's steer), so they drift slowly once it ends; the final position
  is therefore the steered axle's at the end of the lane change (one period), and the run lasts
  ``lane_change_after_s`` longer, long enough for the last axle's overshoot.

Every engine is driven by the same tabulated steer angles as the linear prediction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from combistab.derive import (
    PBS_YAW_RATE_THRESHOLD_RAD_S,
    SteerModel,
    least_damping_ratios,
    overshoot,
    peak_ratio,
    peak_ratio_damping,
    vehicle_modal_analysis,
    yaw_rate_rows,
)

from ._lateral_figures import LATERAL_FIGURES
from ._static_loads import STANDARD_GRAVITY_M_PER_S2
from ._steer_input import SteerInput

G = STANDARD_GRAVITY_M_PER_S2

PBS_YAW_DAMPING_MIN = 0.15
"""PBS pass level of yaw damping (at 100 km/h), measured by peak ratio after a pulse steer."""

PBS_OFFTRACKING_LEVELS_M = (0.6, 0.8, 1.0, 1.2)
"""PBS high-speed transient offtracking limits [m] of levels 1-4."""

PBS_RA_NOTE = (
    "not judged: PBS limits rearward amplification to 5.7 x the static rollover threshold, "
    "which a model without roll cannot give"
)


@dataclass(frozen=True)
class Manoeuvres:
    """The manoeuvres' settings (see the module docstring); accelerations in m/s^2, times in s."""

    pulse_duration_s: float = 0.5
    pulse_peak_mps2: float = 0.2 * G
    pulse_record_s: float = 15.0
    sine_frequency_hz: float = 0.4
    sine_peak_mps2: float = 0.15 * G
    sine_record_s: float = 12.0
    lane_change_frequency_hz: float = 0.4
    lane_change_peak_mps2: float = 0.15 * G
    lane_change_after_s: float = 6.0
    sample_step_s: float = 0.01

    def scaled(self, factor: float) -> Manoeuvres:
        """The same manoeuvres with every acceleration target times ``factor`` (small-amplitude runs)."""
        return Manoeuvres(
            **{
                **self.__dict__,
                "pulse_peak_mps2": self.pulse_peak_mps2 * factor,
                "sine_peak_mps2": self.sine_peak_mps2 * factor,
                "lane_change_peak_mps2": self.lane_change_peak_mps2 * factor,
            }
        )


@dataclass(frozen=True)
class Signals:
    """What the measures read, from the linear model or an engine run, at ``t`` (n_t,) [s]:
    yaw_rates (n_t, N), articulation (n_t, N-1), cm_lateral_acceleration (n_t, N),
    axle_lateral_acceleration (n_t, n_axles), axle_lateral_position (n_t, n_axles) [m]."""

    t: np.ndarray
    yaw_rates: np.ndarray
    articulation: np.ndarray
    cm_lateral_acceleration: np.ndarray
    axle_lateral_acceleration: np.ndarray
    axle_lateral_position: np.ndarray


def linear_signals(response) -> Signals:
    """:class:`Signals` of a :class:`combistab.derive.SteerResponse`."""
    return Signals(
        response.t,
        response.yaw_rates,
        response.articulation,
        response.cm_lateral_acceleration,
        response.axle_lateral_acceleration,
        response.axle_lateral_position,
    )


def run_signals(vehicle, result) -> Signals:
    """:class:`Signals` of an engine's lateral run (its states and its :class:`Motion`): yaw rates
    and articulation from the states, accelerations from the motion, each axle's lateral position
    from its unit's pose (the axle centre at x_m - cm_x_m ahead of the mass centre)."""
    n_units = len(vehicle.units)
    joints = n_units - 1
    x = result.x
    rates = x @ yaw_rate_rows(n_units).T
    poses = result.motion.poses
    positions = []
    for i, unit in enumerate(vehicle.units):
        for axle in unit.axles:
            positions.append(poses[:, i, 1] + (axle.x_m - unit.cm_x_m) * np.sin(poses[:, i, 2]))
    return Signals(
        result.t,
        rates,
        x[:, :joints],
        result.motion.cm_lateral_acceleration,
        result.motion.axle_lateral_acceleration,
        np.column_stack(positions),
    )


def yaw_damping(signals: Signals, unit_names, threshold: float, direction: float) -> dict:
    """``{damping_ratio, per_unit, peaks, articulation}`` of a pulse-steer response, yaw-rate peaks
    counted from the first reaching ``threshold`` [rad/s] on the pulse's side (``direction`` +1:
    to the left)."""
    per_unit, peaks = {}, {}
    for i, name in enumerate(unit_names):
        measured = peak_ratio_damping(
            signals.t, signals.yaw_rates[:, i], threshold=threshold, direction=direction
        )
        per_unit[name] = measured.damping_ratio
        peaks[name] = measured.document()
    articulation = {}
    for j in range(signals.articulation.shape[1]):
        angle = signals.articulation[:, j]
        largest = float(np.max(np.abs(angle)))
        if largest > 0:
            # an articulation swings first against the pulse or with it: read from its largest side
            side = float(np.sign(angle[np.argmax(np.abs(angle))]))
            measured = peak_ratio_damping(signals.t, angle, threshold=0.05 * largest, direction=side)
            articulation[f"phi_{j + 1}"] = measured.damping_ratio
    return {
        "damping_ratio": min(per_unit.values()),
        "per_unit": per_unit,
        "peaks": peaks,
        "articulation": articulation,
    }


def rearward_amplification(signals: Signals, steered_axle: int) -> tuple[float, float]:
    """(lateral-acceleration RA, yaw-rate RA) of a single-sine response."""
    acceleration = peak_ratio(
        signals.t, signals.cm_lateral_acceleration[:, -1], signals.axle_lateral_acceleration[:, steered_axle]
    )
    yaw = peak_ratio(signals.t, signals.yaw_rates[:, -1], signals.yaw_rates[:, 0])
    return acceleration, yaw


def offtracking(signals: Signals, steered_axle: int, end_s: float) -> float:
    """The last axle's overshoot [m] beyond the steered axle's lateral position at ``end_s`` [s],
    the end of the lane change (see :class:`Manoeuvres`)."""
    k = int(np.argmin(np.abs(signals.t - end_s)))
    final = float(signals.axle_lateral_position[k, steered_axle])
    return overshoot(signals.axle_lateral_position[:, -1], final)


def steered_to_last_axle_m(vehicle) -> float:
    """Distance [m] from the (first) steered axle to the last axle along the straight chain."""
    position, x_last = 0.0, None
    for i, unit in enumerate(vehicle.units):
        origin = position
        x_last = origin + unit.axles[-1].x_m
        if i == 0:
            x_steered = origin + unit.axles[vehicle.steered_axles[0]].x_m
        if unit.rear_hitch_x_m is not None:
            position = origin + unit.rear_hitch_x_m
    return x_steered - x_last


UNFINISHED_OFFTRACKING_M = 0.01
"""An overshoot below -1 cm means the last axle never reached the steered axle's final lateral
position in the run: no figure (a value of -1 cm to 0 is a settled approach from below: 0)."""


def offtracking_level(value_m: float) -> int | None:
    """The best PBS level (1-4) whose offtracking limit ``value_m`` meets, None for none."""
    for level, limit in enumerate(PBS_OFFTRACKING_LEVELS_M, start=1):
        if max(value_m, 0.0) <= limit:
            return level
    return None


@dataclass(frozen=True)
class LateralStudy:
    """The measures at one speed: ``document`` (JSON-ready, the keys of ``combistab lateral
    --json``) and ``arrays`` (histories for plots and recordings): ``pulse_t_s``, ``lane_t_s``
    [s] and per source S (``linear`` and each engine that completed) ``S_pulse_yaw_rates``
    (n_t, N) [rad/s], ``S_lane_steered_y_m``, ``S_lane_last_y_m`` (n_t,) [m] (the steered and the
    last axle's lateral positions in the lane change); ``damping_curve_speed_mps`` and
    ``damping_curve_ratio`` when asked for."""

    document: dict
    arrays: dict


def lateral_study(
    vehicle,
    speed_mps: float,
    *,
    engines=(),
    manoeuvres: Manoeuvres | None = None,
    speed_range_mps=(1.0, 60.0),
    frequencies_hz=None,
    budget_s: float = 300.0,
    damping_curve_speeds_mps=None,
) -> LateralStudy:
    """Every measure of the module docstring for ``vehicle`` at ``speed_mps`` [m/s], predicted and
    measured in each of ``engines`` (built :class:`~combistab.engines.Engine` objects with
    ``lateral``); the least eigenvalue damping at ``damping_curve_speeds_mps`` too, if given."""
    manoeuvres = manoeuvres or Manoeuvres()
    names = [unit.name for unit in vehicle.units]
    analysis = vehicle_modal_analysis(vehicle, speed_mps, speed_range_mps=speed_range_mps)
    model = SteerModel(vehicle, speed_mps)
    steered = model.steered_axle_index()
    pulse = model.scaled_to_steered_axle(
        SteerInput.pulse(0.01, manoeuvres.pulse_duration_s),
        manoeuvres.pulse_peak_mps2,
        manoeuvres.pulse_record_s,
    )
    sine = model.scaled_to_steered_axle(
        SteerInput.sine(0.01, manoeuvres.sine_frequency_hz),
        manoeuvres.sine_peak_mps2,
        manoeuvres.sine_record_s,
    )
    notes = []
    if analysis.damping_ratio_min is not None and analysis.damping_ratio_min < 0:
        notes.append(
            f"unstable at {speed_mps:g} m/s (least damping {analysis.damping_ratio_min:.3g} < 0, above V_c): "
            "the measured figures describe a growing oscillation over each run's length"
        )
    try:
        lane = model.lane_change(manoeuvres.lane_change_frequency_hz, manoeuvres.lane_change_peak_mps2)
    except ValueError as reason:  # no open-loop path following at this speed: no offtracking
        lane = None
        notes.append(f"no offtracking: {reason}")
    lane_end = 1.0 / manoeuvres.lane_change_frequency_hz
    step = manoeuvres.sample_step_s
    # pbs-assess's 0.25 deg/s and its 0.19-0.21 g belong to its 0.2 g pulse: scaled with the pulse
    # (the response is nearly linear in it), so that a smaller pulse is read the same way
    pulse_scale = manoeuvres.pulse_peak_mps2 / (0.2 * G)
    threshold = PBS_YAW_RATE_THRESHOLD_RAD_S * pulse_scale
    direction = 1.0 if np.max(pulse.angles_rad) >= -np.min(pulse.angles_rad) else -1.0  # the pulse's side
    plan = [("pulse", pulse, manoeuvres.pulse_record_s), ("single_sine", sine, manoeuvres.sine_record_s)]
    if lane is not None:
        # the last axle passes the end of the lane change (where the steered axle was at its
        # end) length / V later; its overshoot comes after that
        length = steered_to_last_axle_m(vehicle)
        record = lane_end + length / speed_mps + manoeuvres.lane_change_after_s
        plan.append(("lane_change", lane, step * math.ceil(record / step - 1e-9)))  # whole samples

    def linear(steer, duration):
        response = model.response(steer, duration)
        every = max(1, round(step / steer.step_s))
        full = linear_signals(response)
        return Signals(*(np.asarray(a)[::every] for a in full.__dict__.values()))

    signals = {"linear": {name: linear(steer, duration) for name, steer, duration in plan}}
    runs = {}
    outside: dict[str, str] = {}  # "engine, manoeuvre" -> the model's range it left (validity flags)
    start = np.zeros(2 * len(vehicle.units))
    for engine in engines:
        results = {
            name: engine.run(speed_mps, start, duration, sample_step=step, steer=steer, budget_s=budget_s)
            for name, steer, duration in plan
        }
        runs[engine.name] = results
        # a manoeuvre whose run did not complete gives no figure (null), its summary says why
        signals[engine.name] = {
            name: run_signals(vehicle, r) for name, r in results.items() if r.status.value == "completed"
        }
        notes += [
            f"{engine.name}, {name}: {r.status.value}: {r.message}"
            for name, r in results.items()
            if r.status.value != "completed"
        ]
        outside.update(
            {
                f"{engine.name}, {name}": "; ".join(r.validity.problems())
                for name, r in results.items()
                if r.status.value == "completed"
                and r.validity is not None
                and r.validity.within_range is False
            }
        )

    frequencies = (
        np.linspace(0.1, 1.0, 91) if frequencies_hz is None else np.asarray(frequencies_hz, dtype=float)
    )
    response = model.frequency_response(frequencies)
    document = {
        "vehicle": vehicle.name,
        "speed_mps": float(speed_mps),
        "modes": [mode.document(names) for mode in analysis.modes],
        "damping_ratio_min": analysis.damping_ratio_min,
        "zero_damping_speed_mps": analysis.zero_damping_speed_mps,
        "manoeuvres": {
            "pulse": {"name": pulse.name, "peak_steer_rad": float(np.max(np.abs(pulse.angles_rad)))},
            "single_sine": {"name": sine.name, "peak_steer_rad": float(np.max(np.abs(sine.angles_rad)))},
            "lane_change": None
            if lane is None
            else {
                "name": lane.name,
                "peak_steer_rad": float(np.max(np.abs(lane.angles_rad))),
                "steer_duration_s": lane.duration_s,
            },
        },
        "yaw_damping": {},
        "rearward_amplification": {"frequency_hz": manoeuvres.sine_frequency_hz},
        "rearward_amplification_yaw_rate": {"frequency_hz": manoeuvres.sine_frequency_hz},
        "frequency_response": {
            "frequency_hz": response["frequency_hz"].tolist(),
            "gain_ratio": response["gain_ratio"].tolist(),
        },
        "frequency_response_yaw_rate": {
            "frequency_hz": response["frequency_hz"].tolist(),
            "gain_ratio": response["yaw_rate_gain_ratio"].tolist(),
        },
        "offtracking_m": {},
        "runs": {
            name: [r.summary() | {"steer": manoeuvre} for manoeuvre, r in results.items()]
            for name, results in runs.items()
        },
        "notes": notes,
    }
    for source, by in signals.items():
        try:
            damping = yaw_damping(by["pulse"], names, threshold, direction) if "pulse" in by else None
        except ValueError as reason:  # e.g. no peak above the threshold
            damping = None
            notes.append(f"{source}: no yaw damping: {reason}")
        document["yaw_damping"][source] = damping
        acceleration, yaw = (
            rearward_amplification(by["single_sine"], steered) if "single_sine" in by else (None, None)
        )
        document["rearward_amplification"][source] = acceleration
        document["rearward_amplification_yaw_rate"][source] = yaw
        lane_signals = by.get("lane_change")
        value = None if lane_signals is None else offtracking(lane_signals, steered, lane_end)
        if value is not None and value < -UNFINISHED_OFFTRACKING_M:
            notes.append(
                f"{source}: no offtracking: the last axle stayed {-value:.3g} m short of the steered axle's "
                "final lateral position for the whole run"
            )
            value = None
        document["offtracking_m"][source] = None if value is None else max(value, 0.0)
    notes += [f"{run}: outside the model's range ({why})" for run, why in outside.items()]
    document["outside_range"] = outside
    for source, by in signals.items():
        if "pulse" in by:  # pbs-assess accepts a pulse run with 0.19-0.21 g at the steer axle
            peak = float(np.max(np.abs(by["pulse"].axle_lateral_acceleration[:, steered]))) / G
            if not 0.19 * pulse_scale <= peak <= 0.21 * pulse_scale:
                notes.append(
                    f"{source}: the pulse gave {peak:.3f} g at the steered axle, outside pbs-assess's "
                    f"{0.19 * pulse_scale:.3g}-{0.21 * pulse_scale:.3g} g"
                )
    document["agreement"] = engine_agreement(document, [name for name in signals if name != "linear"])
    document["pbs"] = pbs_levels(document, speed_mps, standard=manoeuvres == Manoeuvres(), outside=outside)
    arrays = {}
    for source, by in signals.items():
        if "pulse" in by:
            arrays["pulse_t_s"] = by["pulse"].t
            arrays[f"{source}_pulse_yaw_rates"] = by["pulse"].yaw_rates
        if "lane_change" in by:
            arrays["lane_t_s"] = by["lane_change"].t
            arrays[f"{source}_lane_steered_y_m"] = by["lane_change"].axle_lateral_position[:, steered]
            arrays[f"{source}_lane_last_y_m"] = by["lane_change"].axle_lateral_position[:, -1]
    if damping_curve_speeds_mps is not None:
        speeds = np.asarray(damping_curve_speeds_mps, dtype=float)
        arrays["damping_curve_speed_mps"] = speeds
        arrays["damping_curve_ratio"] = least_damping_ratios(vehicle, speeds)
    return LateralStudy(document, arrays)


def engine_agreement(document: dict, engines: list[str]) -> dict:
    """The largest relative difference between any two engines of each measured figure."""
    out = {}
    for key, _, _, figure in LATERAL_FIGURES:
        values = [v for v in (figure(document, name) for name in engines) if v is not None]
        if len(values) >= 2:
            scale = max(abs(v) for v in values)
            out[key] = (max(values) - min(values)) / scale if scale > 0 else 0.0
        else:
            out[key] = None
    return out


def pbs_levels(document: dict, speed_mps: float, *, standard: bool = True, outside=None) -> dict:
    """What the PBS levels say of each measure at this speed, from the first engine that measured
    it (else the linear model); ``passes`` / ``level`` None where nothing measured it, or where the
    manoeuvres are not the rules' (``standard`` False: scaled amplitudes). ``outside``: runs that
    left the model's range ("engine, manoeuvre" -> why), said in the notes of what they decide."""

    def first(values: dict):
        """(source, value): the first engine's figure, else the linear model's, else (None, None)."""
        ordered = [name for name in values if name != "linear"] + ["linear"]
        return next(((name, values[name]) for name in ordered if values.get(name) is not None), (None, None))

    damping_from, damping = first(
        {name: (value or {}).get("damping_ratio") for name, value in document["yaw_damping"].items()}
    )
    off_from, off = first(document["offtracking_m"])
    speed_note = "the rule's speed is 100 km/h" + (
        "" if math.isclose(speed_mps, 100 / 3.6, abs_tol=0.05) else f"; this is {3.6 * speed_mps:.1f} km/h"
    )
    if not standard:
        speed_note += "; not judged: the manoeuvres are not the rules' (scaled amplitudes)"

    def range_note(source, manoeuvre):
        why = (outside or {}).get(f"{source}, {manoeuvre}")
        return f"; from a run outside the model's range ({why})" if why else ""

    return {
        "from": damping_from,
        "yaw_damping": {
            "from": damping_from,
            "value": damping,
            "limit": PBS_YAW_DAMPING_MIN,
            "passes": None if damping is None or not standard else damping >= PBS_YAW_DAMPING_MIN,
            "note": speed_note + range_note(damping_from, "pulse"),
        },
        "offtracking": {
            "from": off_from,
            "value_m": off,
            "level": None if off is None or not standard else offtracking_level(off),
            "limits_m": list(PBS_OFFTRACKING_LEVELS_M),
            "note": speed_note
            + range_note(off_from, "lane_change")
            + "; the lane change here follows its path exactly (the linear model inverted), not the "
            "rule's driver model, so the level is indicative",
        },
        "rearward_amplification": PBS_RA_NOTE,
    }
