"""Executing one run of a batch (a :class:`~._scenario.RunSpec`), in whatever process it lands.

:func:`execute_run` takes the run as a plain dict (picklable for a process pool or a Dask worker)
and returns a :class:`RunOutcome`: a JSON-ready ``document``, named NumPy ``arrays`` (time
histories) and a ``status``. It never raises: an exception becomes status ``failed`` with its
traceback, so one bad run cannot stop a batch. A run whose engine diverged or timed out is a
result (status ``diverged`` / ``timeout``), not a failure.
"""

from __future__ import annotations

import contextlib
import tempfile
import time
import traceback
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ._scenario import text_digest

BRANCH_SPEED_SPAN_MPS = 8.0
"""Predicted amplitude branches are sampled over V_c -+ this span [m/s]."""

BRANCH_SAMPLES = 161

COMPARISON_OFFSETS_MPS = (-4.0, -3.0, -2.0, -1.0, -0.5, -0.25, 0.25, 0.5, 1.0, 2.0, 3.0, 4.0)
"""Speeds V - V_c [m/s] where the unstable-cycle amplitude is stored exactly (report tables)."""
EIGENVALUE_SAMPLES = 120


NOT_APPLICABLE = "not_applicable"
"""The status of a run whose study cannot apply to its loading (e.g. onset without a V_c): a
result with its reason, kept on resume (a retry would fail the same way)."""


class NotApplicable(Exception):
    """Raised by an executor when its study cannot apply to this loading; the message says why."""


@dataclass
class RunOutcome:
    """What one run produced: ``status``, a JSON ``document``, time-history ``arrays``, wall [s]."""

    run_id: str
    status: str
    document: dict[str, Any]
    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    wall_seconds: float = 0.0


class ShippedInputError(Exception):
    """The vehicle text that came with a run does not match its digest (damaged in transit)."""


def _vehicle(spec: dict[str, Any]):
    """The run's vehicle, from the text shipped in the spec (never from this machine's disk)."""
    from ._vehicle_file import load_vehicle_text

    text, source = spec["vehicle_text"], spec["vehicle_path"]
    if text_digest(text) != spec["vehicle_digest"]:
        raise ShippedInputError(
            f"{source}: the shipped vehicle text has digest {text_digest(text)}, "
            f"the client's file {spec['vehicle_digest']}"
        )
    return load_vehicle_text(text, source=source, overrides=spec["parameters"]["loading"] or None)


@contextlib.contextmanager
def _vehicle_file(spec: dict[str, Any]) -> Iterator[Path]:
    """The shipped vehicle text as a private temporary file, for APIs that read a path."""
    with tempfile.TemporaryDirectory(prefix="combistab-vehicle-") as folder:
        path = Path(folder) / Path(spec["vehicle_path"]).name
        path.write_text(spec["vehicle_text"])
        yield path


def _predict(spec, vehicle) -> tuple[str, dict, dict]:
    from combistab.derive import TruncatedSystem, derive, predict, vehicle_parameter_vector
    from combistab.engines import prediction_validity

    parameters = spec["parameters"]
    speed_range = tuple(parameters["speed_range_mps"])
    documents, arrays = {}, {}
    for order in parameters["orders"]:
        prediction = predict(vehicle, order=order, speed_range_mps=speed_range)
        # Where the predicted cycles leave the model's range (the articulation limit), and the fold's flags.
        document = prediction.document() | {"validity": prediction_validity(prediction)}
        critical = prediction.critical.speed_mps
        if critical is not None and prediction.normal_form is not None:
            speeds = np.linspace(
                critical - BRANCH_SPEED_SPAN_MPS, critical + BRANCH_SPEED_SPAN_MPS, BRANCH_SAMPLES
            )
            names = [u.name for u in vehicle.units[1:]]
            # (speed, [unstable, stable] cycle, unit); NaN where that cycle does not exist.
            branch = np.full((len(speeds), 2, len(names)), np.nan)
            for k, speed in enumerate(speeds):
                stable = prediction.radii_stable(speed)
                for amplitudes, is_stable in zip(prediction.amplitudes(speed), stable, strict=True):
                    branch[k, int(is_stable)] = [amplitudes[n] for n in names]
            arrays[f"order{order}_branch_speed_mps"] = speeds
            arrays[f"order{order}_branch_amplitude_rad"] = branch
            # Exact values at fixed offsets from V_c (for tables; the samples above are for plots):
            # the smallest predicted cycle (near V_c, the one born at the Hopf point).
            at_offsets = np.full((len(COMPARISON_OFFSETS_MPS), len(names)), np.nan)
            for k, offset in enumerate(COMPARISON_OFFSETS_MPS):
                branches = prediction.amplitudes(critical + offset)
                if branches:  # the smallest cycle is the one born at the Hopf point
                    at_offsets[k] = [branches[0][n] for n in names]
            arrays[f"order{order}_hopf_cycle_at_offsets_rad"] = at_offsets
            arrays["comparison_offsets_mps"] = np.array(COMPARISON_OFFSETS_MPS)
        documents[f"order{order}"] = document
    derivation = derive(vehicle, order=3)
    system = TruncatedSystem(derivation, vehicle_parameter_vector(derivation, vehicle))
    speeds = np.linspace(speed_range[0], speed_range[1], EIGENVALUE_SAMPLES)
    eigenvalues = np.array([np.sort_complex(np.linalg.eigvals(system.linear(v))) for v in speeds])
    arrays["eigenvalue_speed_mps"] = speeds
    arrays["eigenvalues"] = eigenvalues
    return "completed", {"predictions": documents}, arrays


def _relative_speed(vehicle, p: dict[str, Any]) -> dict[str, float]:
    """A run at V_c + offset: ``speed_mps``, ``critical_speed_mps`` (order 3, in the run's range)
    and the offset; raises NotApplicable when the loading has no V_c there or V would be <= 0."""
    from combistab.derive import predict

    offset = p["speed_relative_to_critical_mps"]
    low, high = p["critical_speed_range_mps"]
    critical = predict(vehicle, order=3, speed_range_mps=(low, high)).critical
    at = f"V_c {'-' if offset < 0 else '+'} {abs(offset):g} m/s"
    if critical.speed_mps is None:
        where = "unstable already at" if critical.unstable_at_lowest_speed else "stable throughout"
        raise NotApplicable(
            f"no V_c to run at {at}: {where} {low:g} to {high:g} m/s "
            "(widen [predict] speed_range_mps, or give speeds_mps)"
        )
    if not critical.speed_mps + offset > 0:
        raise NotApplicable(f"{at} = {critical.speed_mps + offset:.4g} m/s is not a forward speed")
    return {
        "speed_mps": critical.speed_mps + offset,
        "critical_speed_mps": critical.speed_mps,
        "speed_relative_to_critical_mps": offset,
    }


def _simulate(spec, vehicle) -> tuple[str, dict, dict]:
    from combistab.engines import make_engine

    p = dict(spec["parameters"])
    relative = {}
    if "speed_mps" not in p:
        relative = _relative_speed(vehicle, p)
        p["speed_mps"] = relative["speed_mps"]
    engine = make_engine(p["engine"], vehicle)
    initial = np.zeros(len(engine.state_names))
    for state, value in p["disturbance"].items():
        if state not in engine.state_names:
            raise ValueError(
                f"disturbance state {state!r} is not a state of {vehicle.name}: {engine.state_names}"
            )
        initial[engine.state_names.index(state)] = value
    result = engine.run(p["speed_mps"], initial, p["duration_s"], budget_s=p["budget_s"])
    document = (
        result.summary()
        | relative
        | {
            "tyres": engine.vehicle_tyres(),
            "max_abs": {
                name: float(np.max(np.abs(result.state(name)))) if len(result.t) else None
                for name in result.states
            },
        }
    )
    arrays = {
        "t": result.t,
        "x": result.x,
        "slip_angle": result.slip_angle,
        "tyre_force": result.tyre_force,
        "drive_force": result.drive_force,
    }
    envelope = _predicted_envelope(vehicle, p["speed_mps"], initial, result.t)
    if envelope is not None:
        arrays["predicted_envelope"] = envelope
    return result.status.value, document, arrays


def _predicted_envelope(vehicle, speed: float, initial: np.ndarray, times: np.ndarray) -> np.ndarray:
    """The linear prediction of the envelope of phi_1 [rad] (n_t,), for the recording and plots.

    None when the linear equations at this speed have no oscillatory mode (nothing to envelope).
    """
    from combistab.derive import TruncatedSystem, derive, vehicle_parameter_vector
    from combistab.engines import critical_mode_envelope

    derivation = derive(vehicle, order=3)
    a = TruncatedSystem(derivation, vehicle_parameter_vector(derivation, vehicle)).linear(speed)
    try:
        return critical_mode_envelope(a, initial, times)
    except ValueError:
        return None


def _onset(spec, vehicle) -> tuple[str, dict, dict]:
    """The onset search; no V_c: not applicable; budget spent: ``timeout``; a failed run raises."""
    from combistab.engines import SearchTimeout

    from ._onset_study import OnsetNotApplicable, onset_study

    p = spec["parameters"]
    try:
        study = onset_study(
            vehicle, p["engine"], kick=p["kick"], duration_s=p["duration_s"], budget_s=p["budget_s"]
        )
    except OnsetNotApplicable as reason:
        raise NotApplicable(str(reason)) from None
    except SearchTimeout as error:  # a result, run again on resume (the budget is the machine's)
        return "timeout", {"reason": str(error)}, {}
    return "completed", study.document(), {}


def _fig5(spec, vehicle) -> tuple[str, dict, dict]:
    from ._fig5 import Fig5NotApplicable, fig5, fig5_advice

    p = spec["parameters"]
    try:
        study = fig5(
            vehicle,
            lambda_mps=p["lambda_mps"],
            engines=(p["engine"],),
            duration_s=p["duration_s"],
            budget_s=p["budget_s"],
        )
    except Fig5NotApplicable as reason:
        raise NotApplicable(str(reason)) from None
    engine = study.engines[0]
    if engine.error is not None:  # an engine failure inside the search: failed, retried next time
        raise RuntimeError(engine.error)
    arrays = {}
    for label, run in engine.runs.items():
        arrays[f"case_{label}_t"] = run.t
        arrays[f"case_{label}_x"] = run.x
    document = study.document() | {"cycle_shape": _cycle_shape(vehicle, study.speed_mps)}
    # timeout (rerun on resume: the budget is the machine's) and inconclusive (kept: the same runs
    # would end the same way) keep the bracket reached; only a converged threshold is completed.
    if engine.status != "completed":
        advice = fig5_advice(
            engine, budget="[fig5] budget_s", duration="[fig5] duration_s", lambda_="[fig5] lambdas_mps"
        )
        document["reason"] = engine.message + (f"; {advice}" if advice else "")
    return engine.status, document, arrays


def _cycle_shape(vehicle, speed: float) -> dict[str, float] | None:
    """Each articulation's amplitude over phi_1's in the order-3 unstable cycle at ``speed``
    (the critical mode's shape), or None where none is predicted: the Fig. 5 verdict scales its
    tolerance by the largest articulation's amplitude, which on a long chain is not phi_1's."""
    from combistab.derive import predict

    prediction = predict(vehicle, order=3)
    if prediction.normal_form is None:
        return None
    branches = prediction.amplitudes(speed)
    names = [u.name for u in vehicle.units[1:]]
    if not branches or not branches[0][names[0]]:
        return None
    return {name: branches[0][name] / branches[0][names[0]] for name in names}


def _cycles(spec, vehicle) -> tuple[str, dict, dict]:
    from combistab.derive import predict
    from combistab.engines import continuation

    speed_range = spec["parameters"]["speed_range_mps"]
    options = {"speed_range_mps": tuple(speed_range)} if speed_range else {}
    if len(vehicle.units) < 2:
        raise NotApplicable("a single unit has no articulation angle, no Hopf point: nothing to continue")
    # AUTO runs whatever the prediction says (on a loading predicted stable, AUTO finding no Hopf
    # point either is the independent check of that); where a flutter is predicted, AUTO also
    # labels the exact cycles that the report compares with the normal form.
    prediction = predict(vehicle, order=3, **options).critical
    if prediction.speed_mps is not None and prediction.instability == "flutter":
        low, high = prediction.speed_range_mps
        options["labelled_speeds_mps"] = tuple(
            prediction.speed_mps + offset
            for offset in COMPARISON_OFFSETS_MPS
            if low < prediction.speed_mps + offset < high
        )
    result = continuation(vehicle, **options)
    if result.exit_status != 0:  # a failed run: the batch retries it
        raise RuntimeError(f"AUTO-07p exited with status {result.exit_status}: {result.branch_end}")
    return "completed", result.document(), {}


def _generalized_hopf(spec, vehicle) -> tuple[str, dict, dict]:
    """Predicted generalized-Hopf points (K3 = 0) over the loading values, and AUTO's nearest one."""
    with _vehicle_file(spec) as path:  # both APIs read a vehicle file: the shipped text's
        return _generalized_hopf_of_file(path, spec["parameters"])


def _generalized_hopf_of_file(path: Path, p: dict[str, Any]) -> tuple[str, dict, dict]:
    from combistab.derive import LoadingSweep

    values = sorted(p["values"])
    sweep = LoadingSweep(path, p["key"], order=5)
    points = sweep.sweep(values)
    predicted = []
    for left, right in zip(points, points[1:], strict=False):
        found = sweep.generalized_hopf([left, right])
        if found is not None:
            predicted.append(
                {
                    "loading": found.value,
                    "speed_mps": found.critical_speed_mps,
                    "dK3_dd": found.dK3_dd,
                    "K5": found.K5,
                }
            )
    document = {
        "key": p["key"],
        "loading_range": [values[0], values[-1]],
        "predicted": predicted,
        "auto": None,
    }
    if p["auto"]:
        from combistab.engines import generalized_hopf

        result = generalized_hopf(path, p["key"], (values[0], values[-1]), start=p["start"])
        if result.exit_status != 0:
            raise RuntimeError(
                f"AUTO-07p exited with status {result.exit_status} (see its working directory)"
            )
        document["auto"] = result.document()
    return "completed", document, {}


LATERAL_CURVE_SAMPLES = 61
"""Speeds at which a lateral run samples the least eigenvalue damping, for the report's curve."""

_STATUS_RANK = ("completed", "diverged", "timeout", "failed")
"""Run statuses from best to worst: a lateral run is as good as its worst engine run."""


def _lateral(spec, vehicle) -> tuple[str, dict, dict]:
    """The ISO 14791 / PBS measures at one speed, every engine of the study in this run (so that
    each measure is compared between engines on the same steer input)."""
    from combistab.engines import make_engine

    from ._lateral_study import Manoeuvres, lateral_study

    p = spec["parameters"]
    engines = [make_engine(name, vehicle) for name in p["engines"]]
    study = lateral_study(
        vehicle,
        p["speed_mps"],
        engines=engines,
        manoeuvres=Manoeuvres().scaled(p["amplitude_scale"]),
        speed_range_mps=tuple(p["speed_range_mps"]),
        budget_s=p["budget_s"],
        damping_curve_speeds_mps=np.linspace(*p["curve_range_mps"], LATERAL_CURVE_SAMPLES),
    )
    statuses = [run["status"] for runs in study.document["runs"].values() for run in runs]
    status = max(statuses, key=_STATUS_RANK.index, default="completed")
    return status, study.document, study.arrays


EXECUTORS = {
    "predict": _predict,
    "simulate": _simulate,
    "onset": _onset,
    "fig5": _fig5,
    "cycles": _cycles,
    "generalized_hopf": _generalized_hopf,
    "lateral": _lateral,
}


def execute_run(spec: dict[str, Any]) -> RunOutcome:
    """Run one batch run (a RunSpec as a dict: study, run_id, parameters, the vehicle's text)."""
    start = time.perf_counter()
    try:
        vehicle = _vehicle(spec)
        status, document, arrays = EXECUTORS[spec["study"]](spec, vehicle)
    except NotApplicable as reason:
        status, document, arrays = NOT_APPLICABLE, {"reason": str(reason)}, {}
    except Exception as error:  # noqa: BLE001 - recorded as a failed run; the batch goes on
        status, arrays = "failed", {}
        document = {"error": f"{type(error).__name__}: {error}", "traceback": traceback.format_exc()}
    return RunOutcome(spec["run_id"], status, document, arrays, time.perf_counter() - start)
