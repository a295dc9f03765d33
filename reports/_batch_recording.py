"""One rerun recording (.rrd) per batch, built from the stored runs (timeline ``sim_time``).

Entity paths name loadings, speeds and engines in words (``d1=0.50 m``, ``V=24 m/s``, escaped
with ``rerun.escape_entity_path_part``; a batch without a sweep has ``bundled`` as its loading);
``<case>`` below is ``<loading>/<speed>`` (plus the disturbance when the batch has several):

- ``/inputs/scenario``, ``/inputs/vehicle``: the files as run (text documents);
- ``/articulation/<case>/<engine>/phi_i``: every simulate run's articulation angles [rad], named
  and coloured by engine; ``/articulation/<case>/linear envelope/plus|minus``: the linear
  prediction of phi_1's envelope, cut where it leaves the case's simulated range
  (:func:`~._recording_cases.clipped_envelope`);
- ``/difference/<case>/<engine> - native/phi_i``: each engine's angles minus the reference
  engine's (:data:`~._recording_cases.REFERENCE_ENGINE`) over the time both ran [rad];
- ``/by loading/<speed>/<loading>/phi_i`` (a sweep only): the reference engine's angles again,
  named and coloured by loading, for the overview's one view per speed;
- ``/vehicle/<case>/<engine>``: every run's moving top view to scale (:mod:`._vehicle_drawing`);
- ``/runs/<case>/<engine>/...``: the other signals (states, tyre forces and slip angles per unit,
  drive force; see :func:`~._run_recording.log_run`), like the top view at :data:`DRAWN_RATE_S`;
- ``/fig5/<engine>/[<loading>/]V=V_c-2 m/s/case_<a|b|c>/phi_1`` with the bisected threshold (+-)
  and the predicted order-5 unstable-cycle amplitude (+-) beside the signal as constant series;
- ``/bifurcation/<loading>/...``, ``/eigenvalues/<loading>/...``: the diagrams over V
  (:mod:`._recording_diagrams`);
- ``/verdicts``: every cross-check of ``verdicts.json`` (failed ones first) as a Markdown table;
- ``/batch/runs``: every run with its status (failed and not-applicable ones with their reason)
  and its validity flags, as a Markdown table; ``/batch/outside_range``: a warning log entry per
  result outside the model's range (``engines._validity``).

A simulate run without a sample (timed out or failed before its first step) has no signals; it
is listed in ``/batch/runs`` like every other run. The layout is :mod:`._batch_blueprint`.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from combistab.scenarios import write_atomic

from ._batch_blueprint import batch_blueprint as batch_blueprint
from ._markdown import validity_text
from ._plots import _fig5_cases, sampled
from ._recording_cases import (
    ENVELOPE_MARGIN,
    clipped_envelope,
    difference,
    entity_path,
    loading_vehicle,
    simulation_cases,
    speed_segment,
)
from ._recording_colours import engine_rgb, shade
from ._recording_diagrams import log_bifurcation, log_eigenvalues
from ._recording_lateral import log_lateral

ENVELOPE_GREY = (160, 160, 160)

DRAWN_RATE_S = 0.05
"""Sample spacing of what a batch recording only draws [s] (the top view, the tyre signals, the
states other than the articulation angles): 20 per second, a fifth of the runs' 100, keeps an
A-triple sweep's recording in tens of MB; the articulation angles keep every sample."""


def _stored_result(run, arrays):
    from combistab.engines import RunResult, Status
    from combistab.scenarios import run_speed_mps

    return RunResult(
        engine=run.parameters["engine"],
        speed_mps=run_speed_mps(run),
        states=tuple(run.document["states"]),
        t=arrays["t"],
        x=arrays["x"],
        slip_angle=arrays["slip_angle"],
        tyre_force=arrays["tyre_force"],
        drive_force=arrays["drive_force"],
        status=Status(run.status),
        message=run.document.get("message", ""),
        cost=run.document.get("cost", {}),
        wall_seconds=run.document.get("wall_seconds", 0.0),
    )


def _every(t: np.ndarray) -> int:
    """Every how many samples of ``t`` [s] one is drawn (DRAWN_RATE_S)."""
    return max(1, int(round(DRAWN_RATE_S / float(np.median(np.diff(t)))))) if len(t) > 1 else 1


def _log_case_runs(rec, results, case, vehicles: dict, parts: tuple[str, ...]) -> None:
    """``parts`` ("signals", "top view") of every engine's run of a case, at DRAWN_RATE_S (the
    articulation angles: :func:`_log_case`)."""
    from ._run_recording import log_run

    for engine, run in case.runs.items():
        arrays = run.arrays()
        log_run(
            rec,
            loading_vehicle(results, run, vehicles),
            _stored_result(run, arrays),
            run.document["tyres"],
            signals=case.path("runs", engine),
            top_view=case.path("vehicle", engine),
            colour=engine_rgb(engine),
            name=engine,
            labels=engine == case.reference,
            every=_every(arrays["t"]),
            parts=parts,
        )


def _log_case(rec, results, case) -> None:
    """One case's overlay: every engine's articulation angles (every sample), the clipped
    envelope, each engine's difference from the reference."""
    import rerun as rr

    from ._batch_blueprint import case_peak

    for engine, run in case.runs.items():
        arrays = run.arrays()
        times = [rr.TimeColumn("sim_time", duration=arrays["t"])]
        for i, state in enumerate(s for s in run.document["states"] if s.startswith("phi_")):
            path = case.path("articulation", engine, state)
            column = run.document["states"].index(state)
            rec.send_columns(path, indexes=times, columns=rr.Scalars.columns(scalars=arrays["x"][:, column]))
            # One legend entry per engine: its angles share the name, phi_2, phi_3 ... lighter.
            rec.log(path, rr.SeriesLines(names=[engine], colors=[shade(engine_rgb(engine), i)]), static=True)
    reference = case.runs[case.reference].arrays()
    if "predicted_envelope" in reference:
        t, envelope = clipped_envelope(
            reference["t"], reference["predicted_envelope"], ENVELOPE_MARGIN * case_peak(case)
        )
        for sign, suffix in ((1, "plus"), (-1, "minus")):
            path = case.path("articulation", "linear envelope", suffix)
            rec.send_columns(
                path,
                indexes=[rr.TimeColumn("sim_time", duration=t)],
                columns=rr.Scalars.columns(scalars=sign * envelope),
            )
            rec.log(
                path,
                rr.SeriesLines(names=["linear envelope of phi_1"], colors=[ENVELOPE_GREY], widths=[1.0]),
                static=True,
            )
    n = sum(1 for s in case.runs[case.reference].document["states"] if s.startswith("phi_"))
    for engine, run in case.runs.items():
        if engine == case.reference:
            continue
        arrays = run.arrays()
        t, delta = difference(reference["t"], reference["x"][:, :n], arrays["t"], arrays["x"][:, :n])
        largest = np.max(np.abs(delta), axis=0, initial=0.0)
        for i in range(n):
            path = case.path("difference", f"{engine} - {case.reference}", f"phi_{i + 1}")
            rec.send_columns(
                path,
                indexes=[rr.TimeColumn("sim_time", duration=t)],
                columns=rr.Scalars.columns(scalars=delta[:, i]),
            )
            rec.log(
                path,
                rr.SeriesLines(
                    names=[f"{engine} - {case.reference}, largest {np.max(largest):.1e}"],
                    colors=[shade(engine_rgb(engine), i)],
                ),
                static=True,
            )


def _log_by_loading(rec, results, case, loadings: list[str]) -> None:
    """A sweep's case once more for the overview: the reference engine's angles under
    :func:`~._batch_blueprint.sweep_path`, named and coloured by loading (every angle of a
    loading in its colour: shades of eight colours would no longer tell the loadings apart)."""
    import rerun as rr
    from combistab.scenarios import loading_text

    from ._batch_blueprint import sweep_path
    from ._recording_colours import loading_rgb

    run = case.runs[case.reference]
    arrays = run.arrays()
    colour = loading_rgb(loadings.index(case.loading), len(loadings))
    times = [rr.TimeColumn("sim_time", duration=arrays["t"])]
    for state in (s for s in run.document["states"] if s.startswith("phi_")):
        path = sweep_path(case, state)
        column = run.document["states"].index(state)
        rec.send_columns(path, indexes=times, columns=rr.Scalars.columns(scalars=arrays["x"][:, column]))
        rec.log(
            path,
            rr.SeriesLines(names=[loading_text(run, results.sweep)], colors=[colour]),
            static=True,
        )


def _fig5_path(results, run, engine: str) -> str:
    """``/fig5/<engine>/<loading>/<speed>`` of a Fig. 5 run, in words."""
    from combistab.scenarios import loading_path_segment

    lam = run.document.get("lambda_mps", run.parameters.get("lambda_mps"))
    parts = [loading_path_segment(run, results.sweep)] if run.loading is not None else []
    return entity_path("fig5", engine, *parts, f"V=V_c{'-' if lam < 0 else '+'}{abs(lam):g} m/s")


def _log_fig5(rec, results, run) -> list[str]:
    import rerun as rr

    arrays = run.arrays()
    engine = run.document["engines"][0]
    base = _fig5_path(results, run, engine["engine"])
    predicted = (run.document.get("predicted_unstable_cycle_rad") or {}).get("order5")
    cases = _fig5_cases(run)
    colours = {"a": (120, 200, 120), "b": (90, 160, 255), "c": (230, 80, 80)}
    for case in cases:
        label = case["label"]
        t, x = arrays[f"case_{label}_t"], arrays[f"case_{label}_x"]
        times = [rr.TimeColumn("sim_time", duration=t)]
        path = f"{base}/case_{label}/phi_1"
        rec.send_columns(path, indexes=times, columns=rr.Scalars.columns(scalars=x[:, 0]))
        rec.log(
            path,
            rr.SeriesLines(names=[f"case {label}"], colors=[colours.get(label, (200, 200, 200))]),
            static=True,
        )
    span = max(len(arrays[f"case_{c['label']}_t"]) for c in cases)
    t = next(arrays[f"case_{c['label']}_t"] for c in cases if len(arrays[f"case_{c['label']}_t"]) == span)
    times = [rr.TimeColumn("sim_time", duration=t)]
    for name, value, words in (
        ("threshold", engine.get("threshold_rad"), "bisected threshold"),
        ("predicted_order5", predicted, "order-5 unstable cycle"),
    ):
        if value is None:
            continue
        for sign, suffix in ((1, "plus"), (-1, "minus")):
            path = f"{base}/{name}_{suffix}"
            rec.send_columns(
                path, indexes=times, columns=rr.Scalars.columns(scalars=np.full(len(t), sign * value))
            )
            rec.log(
                path,
                rr.SeriesLines(
                    names=[words], colors=[(200, 200, 200) if name == "threshold" else (255, 200, 0)]
                ),
                static=True,
            )
    return [base]


def _cell(value) -> str:
    return "-" if value is None else f"{value:.4g}" if isinstance(value, float) else str(value)


def verdicts_markdown(verdicts: list[dict]) -> str:
    """The verdicts as a Markdown table, failed ones first, with a one-line summary above it."""
    failed = [v for v in verdicts if not v.get("pass")]
    gated = [v for v in failed if v.get("gate")]
    lines = [
        f"**{len(verdicts) - len(failed)} of {len(verdicts)} checks passed**; {len(failed)} failed"
        + (f", {len(gated)} of them gated (CI)" if gated else " (none gated: findings about the theory)"),
        "",
        "| | check | case | measured | reference | difference | tolerance | note |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for v in failed + [v for v in verdicts if v.get("pass")]:
        unit = f" {v['unit']}" if v.get("unit") else ""
        difference = "-" if v.get("difference") is None else f"{v['difference']:+.2e}"
        lines.append(
            f"| {'pass' if v.get('pass') else '**FAIL**'} | {v.get('check', '')} | {v.get('case') or '-'} "
            f"| {_cell(v.get('measured'))}{unit} | {_cell(v.get('reference'))}{unit} | {difference} "
            f"| {_cell(v.get('tolerance'))} | {(v.get('note') or '').replace('|', '/')} |"
        )
    return "\n".join(lines)


def _log_verdicts(rec, results) -> None:
    import rerun as rr

    path = results.out_dir / "verdicts.json"
    if not path.exists():
        text = "no verdicts.json in the batch folder (`combistab report DIR` writes it)"
    else:
        document = json.loads(path.read_text())
        verdicts = document["verdicts"] if isinstance(document, dict) else document
        text = verdicts_markdown(verdicts)
    rec.log("/verdicts", rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN), static=True)


def _run_validity(run) -> str:
    """A run's validity cell (simulate: its flags; cycles, fig5, predict: their articulation)."""
    from ._markdown import _case_outside, _cycles_outside, _prediction_range

    d = run.document
    if run.study == "simulate":
        return validity_text(d.get("validity"))
    if run.study == "cycles" and run.status == "completed":
        return _cycles_outside(d.get("validity")) or validity_text(d.get("validity"))
    if run.study == "fig5" and run.status == "completed":
        cases = [c for e in d.get("engines") or [] for c in e.get("cases") or [] if _case_outside(c)]
        return ("OUTSIDE: case(s) " + ", ".join(c["label"] for c in cases) + " past 30 deg") if cases else "-"
    if run.study == "predict" and run.status == "completed":
        return "; ".join(
            f"{order}: {_prediction_range(o.get('validity'))}"
            for order, o in (d.get("predictions") or {}).items()
        )
    return "-"


def _log_runs(rec, results) -> None:
    """``/batch/runs`` (every run's status, reason and validity) and ``/batch/outside_range``."""
    import rerun as rr
    from combistab.scenarios import loading_text

    rows = [
        "| run | loading | engine, speed | status | model's range | reason |",
        "|---|---|---|---|---|---|",
    ]
    for run in results.runs:
        validity = _run_validity(run)
        reason = run.reason.splitlines()[0] if run.reason else ""
        what = ", ".join(
            ([run.parameters["engine"]] if "engine" in run.parameters else [])
            + ([speed_segment(run).replace("=", " = ")] if run.study == "simulate" else [])
        )
        rows.append(
            f"| `{run.run_id}` | {loading_text(run, results.sweep)} | {what or '-'} | {run.status} "
            f"| {validity} | {reason.replace('|', '/')} |"
        )
        if "OUTSIDE" in validity:
            rec.log(
                "/batch/outside_range",
                rr.TextLog(
                    f"{run.run_id}: outside the model's range: {validity}", level=rr.TextLogLevel.WARN
                ),
                static=True,
            )
    rec.log("/batch/runs", rr.TextDocument("\n".join(rows), media_type=rr.MediaType.MARKDOWN), static=True)


def write_batch_recording(results, path: str | Path, *, active_tab: int | str | None = None) -> Path:
    """Write the batch's .rrd (see the module docstring) atomically and return its path; the
    viewer opens it on ``active_tab`` (index or name; default the overview)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, lambda temporary: _write_batch_rrd(results, temporary, active_tab))
    return path


def _write_batch_rrd(results, path: Path, active_tab=None) -> None:
    """The batch's recording, complete in ``path`` when this returns."""
    import rerun as rr

    rec = rr.RecordingStream("combistab", recording_id=f"batch-{results.name}")
    blueprint, _ = batch_blueprint(results, active_tab=active_tab)
    rec.save(path, default_blueprint=blueprint)
    rec.log("/inputs/scenario", rr.TextDocument(results.scenario_text, media_type="text/plain"), static=True)
    rec.log("/inputs/vehicle", rr.TextDocument(results.vehicle_text, media_type="text/plain"), static=True)
    rec.log(
        "/notes/single_engine",
        rr.TextDocument("Only one engine ran this case: add engines to [simulate] to compare them."),
        static=True,
    )
    # What the overview shows first, so that the viewer has it while the rest streams in.
    _log_verdicts(rec, results)
    log_bifurcation(rec, results)
    cases = simulation_cases(results, [r for r in results.of("simulate") if sampled(r)])
    loadings = list(dict.fromkeys(c.loading for c in cases))
    for case in cases:
        _log_case(rec, results, case)
        if len(loadings) > 1:
            _log_by_loading(rec, results, case, loadings)
    for run in results.of("fig5"):
        if run.status == "completed" and _fig5_cases(run):
            _log_fig5(rec, results, run)
    log_eigenvalues(rec, results)
    log_lateral(rec, results)
    _log_runs(rec, results)
    vehicles: dict = {}
    for parts in (("top view",), ("signals",)):
        for case in cases:
            _log_case_runs(rec, results, case, vehicles, parts)
    rec.flush()
    rec.disconnect()
