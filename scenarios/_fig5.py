"""The paper's Fig. 5 cases: disturbances below the critical speed that decay or grow.

At V = V_c + lambda (lambda < 0, the stable side of a subcritical Hopf point) the straight-line
motion is stable but an unstable limit cycle surrounds it. For every engine:

1. the threshold amplitude of phi_1 along the critical eigenvector is bisected
   (:func:`combistab.engines.disturbance_threshold`);
2. three cases are run: (a) a small disturbance (``small_fraction`` of the threshold), which
   decays; (b) and (c) just below and just above the threshold (by ``margin``), which decay and
   grow respectively.

The thresholds are compared with the predicted unstable-cycle amplitude of phi_1 at order 3 and
order 5 (:func:`combistab.derive.predict`), and with the amplitude of that cycle computed by
shooting on the full nonlinear equations (the exact value the predictions approximate).

Every search is bounded: each engine's bisection and cases share a wall-clock ``budget_s``
(spent: that engine's status is ``timeout``, with the bracket reached), shooting gets at most
``SHOOTING_BUDGET_S``, 90 degrees of articulation and 30 Newton steps ("no cycle found near ..."
otherwise). An engine run that fails makes that engine's status ``failed`` (never a bracket); a
bisection that ends without a threshold for a reason a rerun would not change (a run too short
to decide, no growing start up to 1.2 rad, its runs spent) makes it ``inconclusive``. The cases
are run only around a converged threshold (around the midpoint of an open or wide bracket they
would demonstrate nothing). A vehicle without a subcritical Hopf point, or without a predicted
cycle (or oscillatory mode) at V_c + lambda > 0, raises :class:`Fig5NotApplicable`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from combistab.engines import Validity

from ._vehicle import Vehicle

if TYPE_CHECKING:
    from combistab.engines import Threshold

FIG5_BUDGET_S = 900.0
"""Default wall-clock budget [s] of each engine's bisection and cases (8-20 s on the bundled vehicles)."""

SHOOTING_BUDGET_S = 120.0
"""Wall-clock budget [s] of the shooting search for the exact cycle (1.5 s on the bundled vehicles)."""

RUN_BUDGET_S = 300.0
"""Wall-clock budget [s] of one engine run (a 120 s run takes 0.3-1 s on the bundled vehicles)."""


FIG5_DURATION_RANGE_S = (20.0, 3600.0)
"""Allowed length of each run [s] (exclusive, inclusive): peaks in the first 5 s are ignored and
a run must then leave the cycle's neighbourhood; at most an hour simulated."""

COMPLETED, TIMEOUT, INCONCLUSIVE, FAILED = "completed", "timeout", "inconclusive", "failed"
"""An engine's status in the study (see :class:`Fig5Engine`)."""


class Fig5NotApplicable(ValueError):
    """The study cannot apply to this vehicle or loading (no subcritical Hopf point, no cycle).

    ``key``: the parameter that makes it so (``"lambda_mps"``: V_c + lambda is not a speed with
    an unstable cycle), or None when it is the vehicle itself.
    """

    def __init__(self, message: str, *, key: str | None = None):
        super().__init__(message)
        self.key = key


@dataclass(frozen=True)
class Fig5Case:
    """One demonstration run: its label, start amplitude [rad], outcome and when it was decided,
    its largest |phi_1| [rad] (None without samples), status and the run's validity flags
    (articulation, slip and drive force against the model's range)."""

    label: str
    amplitude_rad: float
    outcome: str
    decided_at_s: float
    max_phi_rad: float | None
    status: str
    validity: Validity | None = None


@dataclass(frozen=True)
class Fig5Engine:
    """One engine's threshold and cases; ``error`` is set (and the rest empty) if it failed.

    ``status``: ``completed`` (a converged threshold and all three cases), ``timeout`` (the
    budget was spent: the bracket reached and the cases run so far are kept), ``inconclusive``
    (the bisection ended without converging: the bracket reached, no cases) or ``failed``;
    ``message`` says why when it is not ``completed``.
    """

    engine: str
    threshold: Threshold | None = None
    cases: list[Fig5Case] = field(default_factory=list)
    runs: dict = field(default_factory=dict, repr=False)
    wall_seconds: float = 0.0
    error: str | None = None
    status: str = COMPLETED
    message: str = ""


@dataclass(frozen=True)
class Fig5Result:
    """The Fig. 5 study of one vehicle (see the module docstring)."""

    vehicle: str
    critical_speed_mps: float
    lambda_mps: float
    speed_mps: float
    kind: str
    predicted_order3_rad: float | None
    predicted_order5_rad: float | None
    cycle_rad: float | None
    cycle_error: str | None
    engines: list[Fig5Engine]

    def document(self) -> dict:
        """A JSON-ready summary (no time histories)."""

        no_cycle = f"no unstable cycle at V = {self.speed_mps:.6g} m/s in this truncated form"
        truths = {
            "order3": (self.predicted_order3_rad, no_cycle),
            "order5": (self.predicted_order5_rad, no_cycle),
            "shooting": (self.cycle_rad, f"shooting failed: {self.cycle_error}"),
        }

        def number(entry: dict, key: str, value, reason: str) -> None:
            """``key``: value, or null and ``key_reason`` where it is undefined."""
            defined = value is not None and value == value
            entry[key] = float(value) if defined else None
            if not defined:
                entry[f"{key}_reason"] = reason

        engines = []
        for e in self.engines:
            entry = {"engine": e.engine, "status": e.status, "error": e.error, "wall_seconds": e.wall_seconds}
            if e.status != COMPLETED:
                entry["reason"] = e.message or e.error
            if e.threshold is not None:
                t = e.threshold
                entry["message"] = t.message
                no_decay = f"no decaying start was found ({t.status}: {t.message})"
                no_growth = f"no growing start was found ({t.status}: {t.message})"
                # An unconverged bracket's midpoint is no threshold: null, with why (the ends are kept).
                unconverged = f"the bisection did not converge ({t.status}: {t.message})"
                threshold = t.threshold_rad if t.converged else None
                number(entry, "threshold_rad", threshold, unconverged)
                number(entry, "decays_rad", t.decays_rad, no_decay)
                number(entry, "grows_rad", t.grows_rad, no_growth)
                entry["converged"] = t.converged
                entry["bisection_status"] = t.status
                relative: dict = {}
                for name, (truth, reason) in truths.items():
                    value = (threshold - truth) / truth if truth and threshold is not None else None
                    number(relative, name, value, reason if not truth else unconverged)
                entry["relative_difference"] = relative
                entry["bisection_runs"] = [vars(r) for r in t.runs]
                entry["cases"] = [
                    vars(c) | {"validity": None if c.validity is None else c.validity.document()}
                    for c in e.cases
                ]
            engines.append(entry)
        document = {
            "vehicle": self.vehicle,
            "critical_speed_mps": self.critical_speed_mps,
            "lambda_mps": self.lambda_mps,
            "speed_mps": self.speed_mps,
            "kind": self.kind,
        }
        predicted: dict = {}
        number(predicted, "order3", self.predicted_order3_rad, no_cycle)
        number(predicted, "order5", self.predicted_order5_rad, no_cycle)
        document["predicted_unstable_cycle_rad"] = predicted
        number(document, "shooting_cycle_rad", self.cycle_rad, f"shooting failed: {self.cycle_error}")
        document["shooting_error"] = self.cycle_error
        document["engines"] = engines
        return document


def _unstable_cycle_amplitude(prediction, speed: float, name: str) -> float | None:
    """phi_1 amplitude of the smallest predicted cycle at ``speed`` (the unstable one), or None."""
    branches = prediction.amplitudes(speed)
    return branches[0][name] if branches else None


STILL_SECTION_SHARE = 0.1
"""phi_1 is too still for the shooting section when the critical mode moves it less than this
share of its most-moved articulation (A-triple: 1e-3; the bundled two- and four-unit vehicles and
a tail-loaded B-double stay on phi_1)."""


def _shooting_cycle(
    derivation, parameters, speed: float, guess_rad: float, *, budget_s: float = SHOOTING_BUDGET_S
) -> float:
    """phi_1 amplitude of the periodic orbit of the full equations nearest ``guess_rad``.

    Raises ShootingError "no cycle found near ..." when the bounded search ends without one.
    """
    from combistab.derive import CompiledRHS, TruncatedSystem
    from combistab.engines import ShootingError, articulation_bounds, critical_mode, periodic_orbit

    linear = TruncatedSystem(derivation, parameters).linear(speed)
    states = tuple(derivation.states)
    # The section is phi_1 unless the critical mode barely moves it: on a long chain it can be
    # 1e-3 of the last articulation's swing (the A-triple), and a section on a nearly still
    # state leaves Newton with the integration noise; then the articulation it moves most.
    _, by_phi_1 = critical_mode(linear)
    articulations = [i for i, name in enumerate(states) if name.startswith("phi_")]
    most = max(articulations, key=lambda i: abs(by_phi_1[i]))
    section = most if abs(by_phi_1[most]) * STILL_SECTION_SHARE > 1.0 else 0
    value, vector = critical_mode(linear, section)
    # y(t) = a Re(vector exp(i omega t)) crosses y_section = 0 upwards at omega t = -pi/2, where
    # y = a Im(vector); a sets phi_1's amplitude a |vector[0]| to the guess.
    start = guess_rad / abs(vector[0]) * np.imag(vector)
    try:
        orbit = periodic_orbit(
            CompiledRHS(derivation).bound(speed, parameters),
            start,
            2 * np.pi / value.imag,
            section=section,
            bounds=articulation_bounds(states),
            budget_s=budget_s,
            names=states,
        )
    except ShootingError as error:
        raise ShootingError(
            f"no cycle found near phi_1 = {guess_rad:.4g} rad at V = {speed:.6g} m/s: {error}"
        ) from None
    amplitude = float(orbit.amplitude[0])
    if amplitude < 1e-3 * guess_rad:
        # Newton fell onto the straight-line motion (the trivial orbit of a vanishing cycle).
        raise ShootingError(
            f"no cycle found near phi_1 = {guess_rad:.4g} rad at V = {speed:.6g} m/s: Newton converged "
            f"to the straight-line motion (amplitude {amplitude:.2g} rad)"
        )
    return amplitude


def fig5(
    vehicle: Vehicle,
    *,
    lambda_mps: float = -2.0,
    engines: tuple[str, ...] = ("native", "exudyn", "mujoco"),
    duration_s: float = 120.0,
    rtol: float = 2e-3,
    small_fraction: float = 0.2,
    margin: float = 0.02,
    budget_s: float = float("inf"),
) -> Fig5Result:
    """Run the Fig. 5 study (see the module docstring); an engine that fails is recorded, not raised.

    ``budget_s`` [s]: the wall-clock budget of each engine's bisection and cases. Raises
    ValueError for a ``lambda_mps`` that is not finite and negative or a ``duration_s`` outside
    :data:`FIG5_DURATION_RANGE_S`, :class:`Fig5NotApplicable` if the study cannot apply to the
    vehicle (``key="lambda_mps"`` when V_c + lambda is the reason).
    """
    from combistab.derive import TruncatedSystem, derive, predict, vehicle_parameter_vector
    from combistab.engines import (
        Deadline,
        Status,
        classify,
        critical_direction,
        disturbance_threshold,
        make_engine,
    )

    if not (math.isfinite(lambda_mps) and lambda_mps < 0):
        raise ValueError(f"lambda must be finite and < 0 m/s (the stable side of V_c), got {lambda_mps!r}")
    low, high = FIG5_DURATION_RANGE_S
    if not low < duration_s <= high:
        raise ValueError(f"duration must be > {low:g} s and <= {high:g} s, got {duration_s!r}")
    Deadline(budget_s)  # checks it
    if len(vehicle.units) < 2:
        raise Fig5NotApplicable(
            f"{vehicle.source}: Fig. 5 needs a subcritical Hopf point of an articulated vehicle: a single "
            "unit has no articulation angle (no Hopf point): nothing to bisect"
        )
    order3 = predict(vehicle, order=3)
    critical = order3.critical.speed_mps
    if critical is None or order3.kind != "subcritical":
        low, high = order3.critical.speed_range_mps
        if critical is None:
            what = f"no Hopf point in {low:g} to {high:g} m/s"
            if order3.critical.unstable_at_lowest_speed:
                what += f" (unstable, {order3.critical.instability}, over the whole range)"
        elif order3.critical.instability != "flutter":
            kind = order3.critical.instability
            what = f"no Hopf point: the instability at V_c = {critical:.6g} m/s is a {kind}"
        else:
            what = f"its Hopf point at V_c = {critical:.6g} m/s is {order3.kind}"
        raise Fig5NotApplicable(
            f"{vehicle.source}: Fig. 5 needs a subcritical Hopf point (an unstable cycle below V_c): "
            f"{what}: nothing to bisect"
        )
    speed = critical + lambda_mps
    if not speed > 0:
        raise Fig5NotApplicable(
            f"V = V_c + lambda = {critical:.6g} {lambda_mps:+g} = {speed:.6g} m/s is not a forward speed: "
            f"lambda must be > {-critical:.6g} m/s for {vehicle.source}",
            key="lambda_mps",
        )
    order5 = predict(vehicle, order=5)
    name = vehicle.units[1].name
    predicted3 = _unstable_cycle_amplitude(order3, speed, name)
    predicted5 = _unstable_cycle_amplitude(order5, speed, name)
    derivation = derive(vehicle, order=3)
    parameters = vehicle_parameter_vector(derivation, vehicle)
    linear = TruncatedSystem(derivation, parameters).linear(speed)
    try:
        direction = critical_direction(linear)
    except ValueError as error:  # its only one: "the linear equations have no oscillatory mode"
        raise Fig5NotApplicable(
            f"{vehicle.source}: at V = {speed:.6f} m/s (lambda = {lambda_mps:g} m/s) {error}: no "
            "direction to disturb along; choose a lambda closer to 0",
            key="lambda_mps",
        ) from None
    guess = predicted5 or predicted3
    if guess is None:
        raise Fig5NotApplicable(
            f"{vehicle.source}: no unstable limit cycle is predicted at V = {speed:.6f} m/s "
            f"(lambda = {lambda_mps:g} m/s): nothing to start the bisection from",
            key="lambda_mps",
        )
    try:
        cycle, cycle_error = (
            _shooting_cycle(derivation, parameters, speed, guess, budget_s=min(budget_s, SHOOTING_BUDGET_S)),
            None,
        )
    except Exception as error:  # noqa: BLE001 - recorded in the result: the engines still run
        cycle, cycle_error = None, f"{type(error).__name__}: {error}"

    results = []
    for engine_name in engines:
        start = time.perf_counter()
        deadline = Deadline(budget_s)
        try:
            engine = make_engine(engine_name, vehicle)
            threshold = disturbance_threshold(
                engine,
                speed,
                direction,
                guess,
                duration_s=duration_s,
                rtol=rtol,
                budget_s=budget_s,
                run_budget_s=RUN_BUDGET_S,
            )
            status, message = COMPLETED, ""
            if not threshold.converged:
                # No threshold: a timeout is the machine's (a larger budget may converge), any
                # other end the inputs' (the same runs would end the same way).
                status = TIMEOUT if threshold.status == "timeout" else INCONCLUSIVE
                message = f"the bisection did not converge ({threshold.status}: {threshold.message})"
            cases, runs = [], {}
            width = threshold.relative_width if threshold.converged else margin
            # Only around a converged threshold: the midpoint of an unconverged bracket is none.
            plan = (
                [("a", small_fraction), ("b", 1 - max(margin, width)), ("c", 1 + max(margin, width))]
                if threshold.converged
                else []
            )
            amplitudes = [factor * threshold.threshold_rad for _, factor in plan]
            # Independent runs: one batch on an engine that runs cases in parallel.
            batch = (
                iter(
                    engine.run_many(
                        [speed] * len(plan),
                        [a * direction for a in amplitudes],
                        duration_s,
                        # Each run's budget as if one after another, within what is left.
                        budget_s=min(RUN_BUDGET_S * len(plan), deadline.remaining()),
                    )
                )
                if plan and engine.runs_in_parallel and not deadline.spent()
                else None
            )
            for k, ((label, _), amplitude) in enumerate(zip(plan, amplitudes, strict=True)):
                if batch is None and deadline.spent():
                    done = ", ".join(f"({c.label})" for c in cases)
                    status = TIMEOUT
                    message = (
                        f"the wall-clock budget of {budget_s:g} s was spent after the bisection"
                        + (f" and case {done}" if done else "")
                        + f": case{'s' if len(plan) - k > 1 else ''} "
                        + f"{', '.join(f'({m})' for m, _ in plan[k:])} not run"
                    )
                    break
                if batch is not None:
                    run = next(batch)
                else:
                    budget = min(RUN_BUDGET_S, deadline.remaining())
                    run = engine.run(speed, amplitude * direction, duration_s, budget_s=budget)
                outcome, when = classify(run, amplitude)  # raises on a failed run
                if run.status is Status.TIMEOUT:
                    status = TIMEOUT
                    message = message or f"case ({label}) timed out ({run.message})"
                cases.append(
                    Fig5Case(
                        label,
                        amplitude,
                        outcome,
                        when,
                        float(np.max(np.abs(run.state("phi_1")))) if len(run.t) else None,
                        run.status.value,
                        run.validity,
                    )
                )
                runs[label] = run
            results.append(
                Fig5Engine(
                    engine_name,
                    threshold,
                    cases,
                    runs,
                    time.perf_counter() - start,
                    status=status,
                    message=message,
                )
            )
        except Exception as error:  # noqa: BLE001 - one engine failing must not lose the others
            results.append(
                Fig5Engine(
                    engine_name,
                    wall_seconds=time.perf_counter() - start,
                    error=f"{type(error).__name__}: {error}",
                    status=FAILED,
                    message=f"{type(error).__name__}: {error}",
                )
            )
    return Fig5Result(
        vehicle=vehicle.name,
        critical_speed_mps=critical,
        lambda_mps=lambda_mps,
        speed_mps=speed,
        kind=order3.kind,
        predicted_order3_rad=predicted3,
        predicted_order5_rad=predicted5,
        cycle_rad=cycle,
        cycle_error=cycle_error,
        engines=results,
    )


def fig5_lines(result: Fig5Result) -> list[str]:
    """The study as text: the predictions, then one block per engine."""

    def rad(value):
        return "n/a" if value is None or value != value else f"{value:.6f} rad"

    lines = [
        f"{result.vehicle}: Fig. 5 cases at V = V_c {result.lambda_mps:+g} = {result.speed_mps:.6f} m/s "
        f"(V_c = {result.critical_speed_mps:.6f} m/s, {result.kind})",
        f"  unstable limit cycle, amplitude of phi_1: predicted order 3 {rad(result.predicted_order3_rad)}, "
        f"order 5 {rad(result.predicted_order5_rad)}; shooting on the full equations "
        + (rad(result.cycle_rad) if result.cycle_error is None else f"failed ({result.cycle_error})"),
    ]
    truths = (
        ("order 3", result.predicted_order3_rad),
        ("order 5", result.predicted_order5_rad),
        ("shooting", result.cycle_rad),
    )
    for e in result.engines:
        if e.error is not None:
            lines.append(f"  {e.engine}: {e.status}: {e.error}")
            continue
        t = e.threshold
        cost = f"{len(t.runs)} bisection runs, {e.wall_seconds:.1f} s"
        if not t.converged:
            # The midpoint of an unconverged bracket is no threshold: no comparison with it.
            lines.append(
                f"  {e.engine}: {e.status}: threshold NOT converged ({t.status}: {t.message}); "
                f"bracket reached [{rad(t.decays_rad)}, {rad(t.grows_rad)}]; {cost}"
            )
            continue
        versus = ", ".join(
            f"{name} {(t.threshold_rad - truth) / truth:+.2%}" for name, truth in truths if truth is not None
        )
        lines.append(
            f"  {e.engine}: {e.status}: threshold {rad(t.threshold_rad)} "
            f"in [{rad(t.decays_rad)}, {rad(t.grows_rad)}]; vs {versus or 'n/a'}; {cost}"
        )
        for c in e.cases:
            peak = "no samples" if c.max_phi_rad is None else f"max |phi_1| {c.max_phi_rad:.4f} rad"
            lines.append(
                f"    ({c.label}) start {c.amplitude_rad:.6f} rad: {c.outcome} "
                f"(decided at {c.decided_at_s:.1f} s; {peak}; run {c.status})"
            )
            if c.validity is not None and c.validity.text():
                lines.append(f"        {c.validity.text()}")
        if e.status != COMPLETED:
            lines.append(f"    {e.status}: {e.message}")
    return lines


def fig5_advice(engine: Fig5Engine, *, budget: str, duration: str, lambda_: str) -> str:
    """What to change for an answer when ``engine`` is ``timeout`` or ``inconclusive`` ("" else),
    naming the parameters as the caller knows them (``--budget`` or ``budget_s`` ...)."""
    if engine.status == TIMEOUT:
        return f"raise {budget}"
    if engine.status != INCONCLUSIVE:
        return ""
    return {
        "undecided": f"lengthen {duration}: a run near the threshold lingered near the cycle for all of it",
        "unbracketed": f"choose {lambda_} closer to 0 (a smaller cycle) or check the vehicle: no start grew",
    }.get(engine.threshold.status, f"lengthen {duration} or choose {lambda_} closer to 0")
