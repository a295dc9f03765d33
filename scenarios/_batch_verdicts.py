"""A batch's verdicts (:mod:`._verdicts`), derived from its stored runs; nothing is rerun.

One verdict per cross-check the batch's studies allow, per loading:

- ``auto_hopf``: AUTO-07p's Hopf speed (``[cycles]``) vs the predicted V_c (gated);
- ``onset``: each engine's onset speed (``[onset]``) vs V_c, its uncertainty counted (gated);
- ``amplitude``: the order-3 and order-5 normal-form amplitude of phi_1 vs AUTO-07p's first cycle
  at V_c + each stored offset along its branch from the Hopf point; where one of the two is past
  a fold and the other is not they are different cycles, and the verdict is skipped (finding);
- ``fold``: the order-5 fold speed vs AUTO-07p's first fold along that branch (finding);
- ``fig5_threshold``: each engine's Fig. 5 threshold vs the shooting cycle (gated);
- ``engine_agreement``: per simulated case (loading, speed, disturbance), every engine's history
  of the articulations vs native's (else the first full engine's): gated for the full engines,
  within a bound per engine pair from each integrator's error model
  (:func:`._verdicts.engine_tolerance`), a finding for the truncated ones;
- ``lateral_agreement``: per lateral run (loading, speed), each engine's yaw damping, rearward
  amplification (both kinds) and offtracking vs native's (else the first engine's), within 1e-3
  relative (gated).

A gated study whose run ended without its answer (failed, timed out, inconclusive) is a failed
verdict saying so; a run that does not apply (e.g. an onset on a stable loading) gives none.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import numpy as np
from combistab.engines import Validity

from ._lateral_figures import LATERAL_FIGURES
from ._run_store import damaged_runs, read_stored_run
from ._sweep_labels import SweepLabel, loading_text, speed_text
from ._verdicts import (
    AUTO_RELATIVE_TOLERANCE,
    AUTO_WHY,
    FIG5_WHY,
    LATERAL_RELATIVE_TOLERANCE,
    LATERAL_WHY,
    THEORY_RELATIVE_TOLERANCE,
    THEORY_WHY,
    Verdict,
    engine_tolerance,
    onset_verdict,
    relative,
)


def _loading(record: dict) -> str:
    return json.dumps(record["parameters"].get("loading") or {}, sort_keys=True)


@dataclass(frozen=True)
class _Batch:
    """The stored records of one batch, a reader of their arrays, and its ``[vary]``."""

    records: Sequence[dict]
    arrays_of: Callable[[str], dict]
    vary: dict

    def of(self, study: str) -> list[dict]:
        return [r for r in self.records if r["study"] == study]

    def same_loading(self, study: str, record: dict) -> list[dict]:
        return [r for r in self.of(study) if _loading(r) == _loading(record)]

    def prediction(self, record: dict, order: str = "order3") -> dict | None:
        """The completed prediction document of ``record``'s loading at ``order``."""
        for p in self.same_loading("predict", record):
            if p["status"] == "completed" and order in (p["document"].get("predictions") or {}):
                return p["document"]["predictions"][order]
        return None

    def critical_speed(self, record: dict) -> float | None:
        """The predicted V_c [m/s] of ``record``'s loading: from its predictions, else from an
        onset or Fig. 5 run of it (which store the V_c they compared with)."""
        for order in ("order3", "order5"):
            prediction = self.prediction(record, order)
            if prediction is not None:
                return prediction["critical_speed_mps"]
        for study, key in (("onset", "predicted_speed_mps"), ("fig5", "critical_speed_mps")):
            for r in self.same_loading(study, record):
                if r["document"].get(key) is not None:
                    return r["document"][key]
        return None

    def where(self, record: dict, *parts: str) -> dict:
        """``record``'s ``case`` (its loading in words by the ``[vary]`` label, "d1 = 1.104 m",
        then ``parts``) and ``loading``, as :class:`Verdict` fields."""
        loading = record["parameters"].get("loading") or {}
        words = [loading_text(loading, SweepLabel.from_document(self.vary))] if loading else []
        return {"case": ", ".join(words + [p for p in parts if p]), "loading": loading}

    def verdict(self, record: dict, *parts: str, **fields) -> Callable[..., Verdict]:
        """A :class:`Verdict` maker with :meth:`where` and ``fields`` filled in."""
        return partial(Verdict, **self.where(record, *parts), **fields)


def _reason(record: dict) -> str:
    d = record["document"]
    why = d.get("reason") or d.get("error") or ""
    return record["status"].replace("_", " ") + (f": {why}" if why else "")


def _no_answer(make: Callable[..., Verdict], record: dict) -> Verdict:
    """A gated check whose run ended without its answer (failed, timed out, inconclusive)."""
    return make(passed=False, note=f"no answer: {_reason(record)}")


def _outside_text(validity: dict | None) -> str:
    """ "; outside the model's range (articulation 0.66 rad, tyre slip K |tan alpha| 4.27, ...)"
    for raised validity flags (:mod:`combistab.engines._validity`), else ""."""
    if not validity or Validity.from_document(validity).within_range is not False:
        return ""
    raised = []
    if validity.get("articulation_ok") is False:
        raised.append(f"articulation {validity.get('max_articulation_rad', math.nan):.2f} rad")
    if validity.get("slip_saturated") is True:
        raised.append(f"tyre slip K |tan alpha| {validity.get('max_slip_ratio', math.nan):.3g}")
    if validity.get("drive_force_ok") is False:
        raised.append(f"drive force {validity.get('max_drive_force_N', math.nan) / 1e3:.4g} kN")
    return "; outside the model's range (" + ", ".join(raised) + ")"


def _theory_note(passed: bool, what: str, difference: float, where: str) -> str:
    if passed:
        return f"{what} {difference:+.1%} off AUTO's {where}: inside the truncated form's range"
    side = "above" if difference > 0 else "below"
    return f"{what} {abs(difference):.1%} {side} AUTO's {where}: beyond the truncated form's range"


def _auto_verdicts(batch: _Batch) -> list[Verdict]:
    verdicts = []
    for record in batch.of("cycles"):
        if record["status"] == "not_applicable":
            continue
        make = batch.verdict(
            record,
            check="AUTO-07p Hopf speed vs predicted V_c",
            kind="auto_hopf",
            unit="m/s",
            difference_of="AUTO / V_c - 1",
        )
        if record["status"] != "completed":
            verdicts.append(_no_answer(make, record))
            continue
        d = record["document"]
        low, high = d["speed_range_mps"]
        hopf = d.get("hopf_speeds_mps") or []
        critical = batch.critical_speed(record)
        if critical is None:  # predicted stable over its range, or a divergence (no Hopf point)
            prediction = batch.prediction(record) or batch.prediction(record, "order5")
            if prediction is None:  # nothing in the batch predicted this loading: no reference
                note = "skipped: no prediction of this loading in the batch ([predict], [onset]) to compare"
                verdicts.append(make(passed=None, note=note))
                continue
            if prediction.get("instability") == "divergence" or prediction.get("unstable_at_lowest_speed"):
                continue
            inside = [v for v in hopf if low <= v <= high]
            note = (
                f"AUTO finds a Hopf point at {inside[0]:.6f} m/s where none is predicted"
                if inside
                else f"no Hopf point in [{low:g}, {high:g}] m/s, none predicted"
            )
            verdicts.append(make(measured=inside[0] if inside else None, passed=not inside, note=note))
            continue
        make = partial(make, reference=critical, tolerance=AUTO_RELATIVE_TOLERANCE, tolerance_why=AUTO_WHY)
        if not low <= critical <= high:
            note = f"skipped: V_c = {critical:.4f} m/s is outside AUTO's range [{low:g}, {high:g}] m/s"
            verdicts.append(make(passed=None, note=note))
        elif not hopf:
            verdicts.append(make(passed=False, note=f"AUTO found no Hopf point in [{low:g}, {high:g}] m/s"))
        else:
            nearest = min(hopf, key=lambda v: abs(v - critical))
            difference = relative(nearest, critical)
            note = "" if len(hopf) == 1 else f"the nearest of {len(hopf)} Hopf points"
            passed = abs(difference) <= AUTO_RELATIVE_TOLERANCE
            verdicts.append(make(measured=nearest, difference=difference, passed=passed, note=note))
    return verdicts


def _onset_verdicts(batch: _Batch) -> list[Verdict]:
    verdicts = []
    for record in batch.of("onset"):
        if record["status"] == "not_applicable":  # no V_c to find: a stable loading
            continue
        engine = record["parameters"].get("engine")
        check = f"onset speed ({engine}) vs predicted V_c"
        if record["status"] != "completed":
            make = batch.verdict(record, engine, check=check, kind="onset", unit="m/s", engine=engine)
            verdicts.append(_no_answer(make, record))
            continue
        d = record["document"]
        verdicts.append(
            onset_verdict(
                check,
                d["onset_speed_mps"],
                d["uncertainty_mps"],
                d["predicted_speed_mps"],
                samples=len(d.get("sigma_samples") or []),
                engine=engine,
                **batch.where(record, engine),
            )
        )
    return verdicts


def _first_turn_mps(document: dict) -> float | None:
    """The speed [m/s] where AUTO's cycle branch first turns back in V (a fold, located or not),
    None when V is monotone along it; steps below 1e-9 of V are ignored (noise at the start)."""
    speeds = np.asarray((document.get("branch") or {}).get("speed_mps") or [], dtype=float)
    if len(speeds) < 3:
        return None
    steps = np.diff(speeds)
    moving = np.flatnonzero(np.abs(steps) > 1e-9 * np.max(np.abs(speeds)))
    if not len(moving):
        return None
    back = moving[np.sign(steps[moving]) != np.sign(steps[moving[0]])]
    return float(speeds[back[0]]) if len(back) else None


def _amplitude_verdicts(batch: _Batch) -> list[Verdict]:
    """The normal form's amplitude of phi_1 vs AUTO's first cycle at each stored offset."""
    verdicts = []
    for record in batch.of("cycles"):
        predicts = [p for p in batch.same_loading("predict", record) if p["status"] == "completed"]
        critical = batch.critical_speed(record)
        labelled = record["document"].get("labelled_cycles") or []
        if record["status"] != "completed" or not predicts or critical is None or not labelled:
            continue
        arrays = batch.arrays_of(predicts[0]["run_id"])
        offsets = arrays.get("comparison_offsets_mps")
        turn = _first_turn_mps(record["document"])
        for order in (3, 5):
            values = arrays.get(f"order{order}_hopf_cycle_at_offsets_rad")
            prediction = batch.prediction(record, f"order{order}")
            if offsets is None or values is None or prediction is None or not prediction.get("K3"):
                continue
            # The cycle born at the Hopf point lies below V_c where K3 dsigma/dV > 0 (subcritical).
            hopf_side = -1.0 if prediction["K3"] * prediction["growth_slope_per_m"] > 0 else 1.0
            for k, offset in enumerate(offsets):
                speed = critical + offset
                matches = [c for c in labelled if abs(c["speed_mps"] - speed) <= 1e-6 * critical]
                if not matches:
                    continue  # AUTO labelled no cycle there (outside its range, or its branch ended)
                cycle = matches[0]  # the first along the branch: the one nearest the Hopf point
                auto = next(iter(cycle["amplitude_rad"].values()))
                predicted = float(values[k, 0]) if np.isfinite(values[k, 0]) else None
                # Before its first turn in V the branch passes every speed between V_c and the
                # turn once, so the first labelled cycle at such a speed is the Hopf-born one.
                auto_hopf_born = turn is None or (speed - critical) * (turn - speed) >= 0
                predicted_hopf_born = offset * hopf_side > 0
                make = batch.verdict(
                    record,
                    f"V - V_c = {offset:+g} m/s",
                    check=f"order-{order} amplitude of phi_1 vs AUTO-07p",
                    kind="amplitude",
                    reference=auto,
                    unit="rad",
                    difference_of="predicted / AUTO - 1",
                    tolerance=THEORY_RELATIVE_TOLERANCE,
                    tolerance_why=THEORY_WHY,
                    gate=False,
                )
                where = f"{auto:.3g} rad, {abs(offset):g} m/s from V_c"
                outside = _outside_text(cycle.get("validity"))
                if predicted is None:
                    if auto_hopf_born and predicted_hopf_born:
                        note = (
                            f"order {order} predicts no cycle here (past its fold); AUTO has one of {where}"
                        )
                        verdicts.append(make(passed=False, note=note + outside))
                    continue
                if auto_hopf_born != predicted_hopf_born:
                    note = (
                        "skipped: not the same cycle (one is on the branch born at the Hopf point, the "
                        f"other past a fold); AUTO's is {where}"
                    )
                    verdicts.append(make(measured=predicted, passed=None, note=note + outside))
                    continue
                difference = relative(predicted, auto)
                passed = abs(difference) <= THEORY_RELATIVE_TOLERANCE
                note = _theory_note(passed, f"order-{order} amplitude", difference, f"cycle ({where})")
                verdicts.append(
                    make(measured=predicted, difference=difference, passed=passed, note=note + outside)
                )
    return verdicts


def _fold_verdicts(batch: _Batch) -> list[Verdict]:
    """The order-5 fold speed vs AUTO's first fold along its branch from the Hopf point."""
    verdicts = []
    for record in batch.of("cycles"):
        d = record["document"]
        prediction = batch.prediction(record, "order5")
        if record["status"] != "completed" or prediction is None or not d.get("hopf_speeds_mps"):
            continue
        if prediction.get("critical_speed_mps") is None or prediction.get("K5") is None:
            continue
        make = batch.verdict(
            record,
            check="order-5 fold speed vs AUTO-07p's first fold",
            kind="fold",
            unit="m/s",
            difference_of="predicted / AUTO - 1",
            tolerance=THEORY_RELATIVE_TOLERANCE,
            tolerance_why=THEORY_WHY,
            gate=False,
        )
        predicted = prediction.get("fold_speed_mps")
        predicted_amplitude = max((prediction.get("fold_amplitude_rad") or {"": math.nan}).values())
        folds = d.get("folds") or []
        low, high = d["speed_range_mps"]
        if folds:
            fold = folds[0]
            where = f"fold at {max(fold['amplitude_rad'].values()):.2f} rad" + _outside_text(
                fold.get("validity")
            )
            later = f"; {len(folds) - 1} more fold(s) further along the branch" if len(folds) > 1 else ""
            make = partial(make, reference=fold["speed_mps"])
            if predicted is None:
                note = f"order 5 predicts no fold (K3, K5 of one sign); AUTO's first {where}{later}"
                verdicts.append(make(passed=False, note=note))
                continue
            difference = relative(predicted, fold["speed_mps"])
            passed = abs(difference) <= THEORY_RELATIVE_TOLERANCE
            note = _theory_note(passed, "order-5 fold", difference, where)
            note += f" (predicted at {predicted_amplitude:.2f} rad){later}"
            verdicts.append(make(measured=predicted, difference=difference, passed=passed, note=note))
        elif predicted is None:
            verdicts.append(make(passed=True, note="no fold predicted, none on AUTO's branch"))
        elif low <= predicted <= high:
            note = (
                f"order 5 predicts a fold at {predicted_amplitude:.2f} rad; AUTO's branch from the Hopf "
                f"point has none ({d.get('branch_end') or 'branch end unknown'})"
            )
            verdicts.append(make(measured=predicted, passed=False, note=note))
    return verdicts


def _fig5_verdicts(batch: _Batch) -> list[Verdict]:
    verdicts = []
    for record in batch.of("fig5"):
        if record["status"] == "not_applicable":
            continue
        engine, lam = record["parameters"].get("engine"), record["parameters"].get("lambda_mps")
        make = batch.verdict(
            record,
            f"V - V_c = {lam:g} m/s" if lam is not None else "",
            engine,
            check=f"Fig. 5 threshold ({engine}) vs shooting cycle",
            kind="fig5_threshold",
            unit="rad",
            difference_of="threshold / shooting - 1",
            engine=engine,
        )
        d = record["document"]
        e = (d.get("engines") or [{}])[0]
        if record["status"] != "completed" or e.get("threshold_rad") is None:
            verdicts.append(_no_answer(make, record))
            continue
        shooting = d.get("shooting_cycle_rad")
        make = partial(make, measured=e["threshold_rad"])
        if shooting is None:
            verdicts.append(make(passed=None, note=f"skipped: no shooting cycle ({d.get('shooting_error')})"))
            continue
        width = (e["grows_rad"] - e["decays_rad"]) / shooting
        # FIG5_WHY: a is the largest articulation's amplitude (the nonlinearity's size; on a long
        # chain the critical mode lives in the rear angles), phi_1's times the mode's shape ratio.
        shape = d.get("cycle_shape") or {}
        largest = shooting * max([1.0, *(abs(r) for r in shape.values())])
        tolerance = width + largest**2
        difference = relative(e["threshold_rad"], shooting)
        inside = "inside" if e["decays_rad"] <= shooting <= e["grows_rad"] else "outside"
        note = (
            f"bracket [{e['decays_rad']:.6f}, {e['grows_rad']:.6f}] rad ({width:.1e} relative); "
            f"the shooting cycle {inside} it"
        )
        if largest > shooting:
            note += f"; largest articulation's amplitude {largest:.3g} rad (a in the tolerance)"
        verdicts.append(
            make(
                reference=shooting,
                difference=difference,
                tolerance=tolerance,
                tolerance_why=FIG5_WHY,
                passed=abs(difference) <= tolerance,
                note=note,
            )
        )
    return verdicts


def _history(record: dict, arrays: dict) -> tuple[np.ndarray, np.ndarray, str]:
    """(t [s], every articulation angle [rad] as columns (n_t, k), else r [rad/s] (n_t, 1), and a
    name for them) of a simulate run."""
    states = record["document"].get("states") or []
    names = [s for s in states if s.startswith("phi_")] or ["r"]
    label = names[0] if len(names) == 1 else f"phi_1..phi_{len(names)}"
    t, x = arrays.get("t"), arrays.get("x")
    if t is None or x is None or any(n not in states for n in names) or not len(t):
        return np.zeros(0), np.zeros((0, len(names))), label
    return np.asarray(t), np.asarray(x)[:, [states.index(n) for n in names]], label


def _oscillation_frequency(t: np.ndarray, y: np.ndarray) -> float:
    """The rate [rad/s] of the motion in the column of ``y`` (n_t, k) that swings most: the larger
    of its mean frequency (pi per half period between its first and last zero crossing about its
    mean: the phase an integrator's error accumulates over, however the amplitude grows) and its
    RMS rate sqrt(mean(y'^2) / mean(y^2)) (a for a decay exp(-a t), which does not cross); 0 for a
    motion that does not move."""
    if len(t) < 3:
        return 0.0
    column = y[:, int(np.argmax(np.max(np.abs(y), axis=0)))]
    power = float(np.mean(column**2))
    if power == 0.0:
        return 0.0
    rms = math.sqrt(float(np.mean(np.gradient(column, t) ** 2)) / power)
    signs = np.sign(column - np.mean(column))
    crossings = np.flatnonzero(signs[1:] * signs[:-1] < 0)
    if len(crossings) < 2:
        return rms
    return max(rms, math.pi * (len(crossings) - 1) / float(t[crossings[-1]] - t[crossings[0]]))


def _engine_verdicts(batch: _Batch) -> list[Verdict]:
    """Every engine's history of each simulated case vs native's (else the first full engine's)."""
    groups: dict[str, list[dict]] = {}
    for record in batch.of("simulate"):
        # One case: the same parameters but the engine's (a speed given as V_c + offset included).
        case = {k: v for k, v in record["parameters"].items() if k not in ("engine", "budget_s")}
        groups.setdefault(json.dumps(case, sort_keys=True), []).append(record)
    verdicts = []
    for records in groups.values():
        if all(r["status"] == "not_applicable" for r in records):  # no V_c to run at: no case
            continue
        full = [r for r in records if not r["parameters"]["engine"].startswith("truncated")]
        native = [r for r in full if r["parameters"]["engine"] == "native"]
        reference = (native or full or [None])[0]
        if reference is None or len(records) < 2:
            continue
        ref_engine, p = reference["parameters"]["engine"], reference["parameters"]
        ref_t, ref_y, name = _history(reference, batch.arrays_of(reference["run_id"]))
        disturbance = ", ".join(f"{k} = {v:g}" for k, v in (p.get("disturbance") or {}).items())
        for record in records:
            if record is reference:
                continue
            engine = record["parameters"]["engine"]
            truncated = engine.startswith("truncated")
            make = batch.verdict(
                record,
                speed_text(reference),
                disturbance,
                engine,
                check=f"{engine} vs {ref_engine}: simulated {name}",
                kind="engine_agreement",
                unit="rad" if name.startswith("phi_") else "rad/s",
                difference_of=(
                    f"max over t of |{name} - {name} ({ref_engine})| / max |{name} ({ref_engine})|"
                    if ".." not in name
                    else f"max over t, i of |phi_i - phi_i ({ref_engine})| / max |phi_i ({ref_engine})|"
                ),
                gate=not truncated,
                engine=engine,
            )
            if "failed" in (record["status"], reference["status"]):
                note = f"{engine}: {_reason(record)}; {ref_engine}: {_reason(reference)}"
                verdicts.append(make(passed=False, note=note))
                continue
            t, y, _ = _history(record, batch.arrays_of(record["run_id"]))
            span = min(t[-1], ref_t[-1]) if len(t) and len(ref_t) else 0.0
            if span <= 0:
                verdicts.append(make(passed=None, note="skipped: a run without samples"))
                continue
            grid = ref_t[ref_t <= span]
            # Every articulation (on a long chain the critical mode lives in the rear ones), on
            # the common scale of the reference's largest swing.
            ours = np.column_stack([np.interp(grid, t, column) for column in y.T])
            theirs = ref_y[: len(grid)]
            peak = float(np.max(np.abs(theirs)))
            difference = float(np.max(np.abs(ours - theirs)) / peak) if peak > 0 else 0.0
            if truncated:
                tolerance, why = THEORY_RELATIVE_TOLERANCE, THEORY_WHY
            else:
                omega = _oscillation_frequency(grid, theirs)
                tolerance, why = engine_tolerance(engine, ref_engine, omega, span)
            passed = difference <= tolerance
            note = f"over {span:g} s (measured, reference: the peaks of |{name}|)"
            if not truncated:
                note += f"; oscillation at {omega:.3g} rad/s"
            if record["status"] != reference["status"]:
                passed = False
                note += f"; {engine} {_reason(record)}, {ref_engine} {_reason(reference)}"
            if truncated and not passed:
                note += "; beyond the truncated equations' range"
            note += _outside_text(reference["document"].get("validity"))
            verdicts.append(
                make(
                    measured=float(np.max(np.abs(ours))),
                    reference=peak,
                    difference=difference,
                    tolerance=tolerance,
                    tolerance_why=why,
                    passed=passed,
                    note=note,
                )
            )
    return verdicts


def _lateral_verdicts(batch: _Batch) -> list[Verdict]:
    """Each engine's lateral measures vs native's (else the first engine's), per lateral run."""
    verdicts = []
    for record in batch.of("lateral"):
        engines = list(record["parameters"].get("engines") or [])
        if len(engines) < 2:
            continue
        reference = "native" if "native" in engines else engines[0]
        document = record["document"]
        for engine in engines:
            if engine == reference:
                continue
            for _, name, unit, figure in LATERAL_FIGURES:
                make = batch.verdict(
                    record,
                    speed_text(record),
                    check=f"{engine} vs {reference}: {name}",
                    kind="lateral_agreement",
                    unit=unit,
                    difference_of=f"|{name} - {name} ({reference})| / |{name} ({reference})|",
                    tolerance=LATERAL_RELATIVE_TOLERANCE,
                    tolerance_why=LATERAL_WHY,
                    engine=engine,
                )
                if not document.get("yaw_damping"):  # the run failed before measuring
                    verdicts.append(_no_answer(make, record))
                    continue
                ours, theirs = figure(document, engine), figure(document, reference)
                if ours is None or theirs is None:
                    runs = document.get("runs") or {}
                    why = "; ".join(
                        f"{e} {r['steer']}: {r['status']} ({r['message']})"
                        for e in (engine, reference)
                        for r in runs.get(e, [])
                        if r["status"] != "completed"
                    )
                    verdicts.append(make(passed=False, note=f"no answer: {why or 'a run did not complete'}"))
                    continue
                difference = abs(ours - theirs) / abs(theirs) if theirs else abs(ours - theirs)
                verdicts.append(
                    make(
                        measured=ours,
                        reference=theirs,
                        difference=difference,
                        passed=difference <= LATERAL_RELATIVE_TOLERANCE,
                    )
                )
    return verdicts


def batch_verdicts(
    records: Sequence[dict], arrays_of: Callable[[str], dict], *, vary: dict | None = None
) -> list[Verdict]:
    """Every cross-check of a batch (module docstring), from its stored run records (``run_id``,
    ``study``, ``status``, ``parameters``, ``document``); ``arrays_of(run_id)``: a run's stored
    arrays ({} if none); ``vary``: the batch's ``[vary]`` (``key``, ``label``, ``offset``)."""
    batch = _Batch(records, arrays_of, vary or {})
    return (
        _auto_verdicts(batch)
        + _onset_verdicts(batch)
        + _amplitude_verdicts(batch)
        + _fold_verdicts(batch)
        + _fig5_verdicts(batch)
        + _engine_verdicts(batch)
        + _lateral_verdicts(batch)
    )


def folder_verdicts(out_dir: str | Path) -> list[Verdict]:
    """The verdicts of a finished batch folder; ValueError listing the problems when a stored run
    is damaged or missing (as ``combistab report`` refuses such a folder)."""
    out_dir = Path(out_dir)
    problems = damaged_runs(out_dir)
    if problems:
        raise ValueError("\n".join(problems))
    index = json.loads((out_dir / "batch.json").read_text())
    records = [read_stored_run(out_dir / "runs", e["run_id"])[0] for e in index["runs"]]

    def arrays_of(run_id: str) -> dict:
        path = out_dir / "runs" / f"{run_id}.npz"
        if not path.is_file():
            return {}
        with np.load(path) as data:
            return {name: data[name] for name in data.files}

    return batch_verdicts(records, arrays_of, vary=index.get("vary") or {})
