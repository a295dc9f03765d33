"""One rerun recording (.rrd) per batch, built from the stored runs (timeline ``sim_time``).

Entities:

- ``/inputs/scenario``, ``/inputs/vehicle``: the files as run (text documents);
- ``/runs/<engine>/<run>/...``: every simulate run's signals (states, tyre forces and slip
  angles, drive force; see :func:`~._run_recording.log_run`), its articulation angles under
  ``/articulation/<engine>/<run>/phi_i`` (one view per engine gathers them) with the linear
  prediction of phi_1's envelope (+-, ``linear_envelope_*``) beside it, and its top view
  under ``/vehicle/<engine>/<run>``;
- ``/fig5/<engine>/<lambda>/case_<a|b|c>/phi_1`` with the bisected threshold (+-) and the
  predicted order-5 unstable-cycle amplitude (+-) beside the signal as constant series;
- ``/bifurcation/<loading>``: amplitude of phi_1 over V as a 2D plot: x = V [m/s], y = 10 x amplitude
  [rad] (a 2D view keeps equal axis scales: this fills it; the viewer's y axis points down, so
  y is drawn negated), with labelled ticks: the normal form at orders 3 and 5, AUTO-07p's
  branch, the engines' thresholds;
- ``/eigenvalues``: the loci of the eigenvalues of A(V) as a 2D plot, x = Re [1/s],
  y = Im [rad/s] (negated likewise);
- ``/batch/runs``: every run with its status (failed and not-applicable ones with their reason)
  and its validity flags, as a Markdown table; ``/batch/outside_range``: a warning log entry per
  result outside the model's range (``engines._validity``).

A simulate run without a sample (timed out or failed before its first step) has no signals; it
is listed in ``/batch/runs`` like every other run.

The blueprint opens on one layout: vehicle view, articulation angles per engine, bifurcation
diagram; further tabs hold the Fig. 5 cases, the eigenvalue loci and the inputs.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import numpy as np
from combistab.scenarios._json_output import write_atomic

from ._markdown import validity_text
from ._plots import _fig5_cases, sampled

AMPLITUDE_SCALE = 10.0
"""Drawn units per radian of amplitude in the bifurcation diagram (x: 1 per m/s)."""


def _engine_rgb(name: str) -> tuple[int, int, int]:
    """An engine's colour in the plots, as 0-255 RGB (grey for an unknown engine)."""
    from matplotlib.colors import to_rgb

    from ._plots import ENGINE_COLOURS

    return tuple(int(round(255 * c)) for c in to_rgb(ENGINE_COLOURS.get(name, "0.8")))


def _stored_result(run, arrays):
    from combistab.engines import RunResult, Status

    return RunResult(
        engine=run.parameters["engine"],
        speed_mps=run.parameters["speed_mps"],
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


def _label(run) -> str:
    """The run's identifier without its study and engine parts (an entity-path segment)."""
    parts = run.run_id.split("__")[1:]
    engine = run.parameters.get("engine")
    text = "_".join(p for p in parts if p != engine).replace("=", "").replace(".", "p").replace("-", "m")
    return re.sub(r"[^A-Za-z0-9_]", "_", text) or "run"


MAX_DIAGRAM_LOADINGS = 5
"""Above this many loadings (a sweep) the bifurcation diagram shows no normal-form branches."""


def _loading_segment(run) -> str:
    """An entity-path segment naming the run's loading ("bundled" without one)."""
    if run.loading is None:
        return "bundled"
    key, value = run.loading
    return re.sub(r"[^A-Za-z0-9_]", "_", f"{key}={value:.6g}".replace("-", "m").replace(".", "p"))


def _log_fig5(rec, run) -> list[str]:
    import rerun as rr

    arrays = run.arrays()
    engine = run.document["engines"][0]
    lam = f"lambda{run.document['lambda_mps']:g}".replace("-", "m").replace(".", "p")
    base = f"/fig5/{engine['engine']}/{_label(run) if run.loading else lam}"
    predicted = (run.document.get("predicted_unstable_cycle_rad") or {}).get("order5")
    cases = _fig5_cases(run)
    for case in cases:
        label = case["label"]
        t, x = arrays[f"case_{label}_t"], arrays[f"case_{label}_x"]
        times = [rr.TimeColumn("sim_time", duration=t)]
        rec.send_columns(
            f"{base}/case_{label}/phi_1", indexes=times, columns=rr.Scalars.columns(scalars=x[:, 0])
        )
    span = max(len(arrays[f"case_{c['label']}_t"]) for c in cases)
    t = next(arrays[f"case_{c['label']}_t"] for c in cases if len(arrays[f"case_{c['label']}_t"]) == span)
    times = [rr.TimeColumn("sim_time", duration=t)]
    for name, value in (("threshold", engine.get("threshold_rad")), ("predicted_order5", predicted)):
        if value is None:
            continue
        for sign, suffix in ((1, "plus"), (-1, "minus")):
            rec.send_columns(
                f"{base}/{name}_{suffix}",
                indexes=times,
                columns=rr.Scalars.columns(scalars=np.full(len(t), sign * value)),
            )
    return [base]


def _log_bifurcation(rec, results) -> None:
    import rerun as rr

    scale = AMPLITUDE_SCALE
    predictions = [r for r in results.of("predict") if r.status == "completed"]
    if len(predictions) > MAX_DIAGRAM_LOADINGS:  # a sweep: its stability boundary is the figure
        predictions = []
    palette = [(230, 230, 230), (100, 160, 255), (120, 220, 120), (255, 170, 80), (220, 120, 220)]
    colour_of = {
        key: palette[k % len(palette)] for k, key in enumerate(dict.fromkeys(r.loading for r in predictions))
    }
    for run in predictions:
        arrays = run.arrays()
        tag = "" if run.loading is None else f" ({run.loading[0]} = {run.loading[1]:g})"
        for order, colour in ((3, (150, 150, 150)), (5, colour_of[run.loading])):
            if f"order{order}_branch_speed_mps" not in arrays:
                continue
            speeds = arrays[f"order{order}_branch_speed_mps"]
            branch = arrays[f"order{order}_branch_amplitude_rad"][:, :, 0]  # [unstable, stable]
            strips = []
            for b in range(branch.shape[1]):
                ok = np.isfinite(branch[:, b])
                if ok.any():
                    strips.append(np.column_stack([speeds[ok], -scale * branch[ok, b]]))
            if strips:
                rec.log(
                    f"/bifurcation/{_loading_segment(run)}/normal_form_order{order}",
                    rr.LineStrips2D(strips, colors=[colour], labels=[f"normal form, order {order}{tag}"]),
                    static=True,
                )
    for run in [r for r in results.of("cycles") if r.status == "completed"]:
        branch = run.document.get("branch") or {}  # None: no Hopf point in the range
        if branch.get("speed_mps"):
            first = next(iter(branch["amplitude_rad"]))
            points = np.column_stack(
                [branch["speed_mps"], -scale * np.asarray(branch["amplitude_rad"][first], dtype=float)]
            )
            colours = [(214, 39, 40) if s else (255, 152, 150) for s in branch["stable"]]
            rec.log(
                f"/bifurcation/{_loading_segment(run)}/auto",
                rr.Points2D(points, colors=colours, radii=0.08),
                static=True,
            )
    for run in [r for r in results.of("fig5") if r.status == "completed"]:
        for engine in run.document.get("engines") or []:
            if engine.get("threshold_rad") is not None and run.document.get("speed_mps") is not None:
                name = engine["engine"]
                rec.log(
                    f"/bifurcation/{_loading_segment(run)}/threshold/{name}/{_label(run)}",
                    rr.Points2D(
                        [[run.document["speed_mps"], -scale * engine["threshold_rad"]]],
                        colors=[_engine_rgb(name)],
                        radii=0.25,
                    ),
                    static=True,
                )
    low, high = _bifurcation_speeds(results)
    top = 1.0  # rad
    rec.log(
        "/bifurcation/axes",
        rr.LineStrips2D(
            [[[low, 0.0], [high, 0.0]], [[low, 0.0], [low, -AMPLITUDE_SCALE * top]]], colors=[(90, 90, 90)]
        ),
        static=True,
    )
    speed_ticks = np.arange(np.ceil(low / 2) * 2, high + 1e-9, 2.0)
    rec.log(
        "/bifurcation/ticks/speed",
        rr.Points2D(
            np.column_stack([speed_ticks, np.full_like(speed_ticks, 0.35)]),
            radii=0.04,
            labels=[f"{v:g} m/s" for v in speed_ticks],
            colors=[(120, 120, 120)],
        ),
        static=True,
    )
    amplitude_ticks = np.arange(0.1, top + 1e-9, 0.1)
    rec.log(
        "/bifurcation/ticks/amplitude",
        rr.Points2D(
            np.column_stack([np.full_like(amplitude_ticks, low), -AMPLITUDE_SCALE * amplitude_ticks]),
            radii=0.04,
            labels=[f"{a:.1f} rad" for a in amplitude_ticks],
            colors=[(120, 120, 120)],
        ),
        static=True,
    )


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

    rows = ["| run | status | model's range | reason |", "|---|---|---|---|"]
    for run in results.runs:
        validity = _run_validity(run)
        reason = run.reason.splitlines()[0] if run.reason else ""
        rows.append(f"| `{run.run_id}` | {run.status} | {validity} | {reason.replace('|', '/')} |")
        if "OUTSIDE" in validity:
            rec.log(
                "/batch/outside_range",
                rr.TextLog(
                    f"{run.run_id}: outside the model's range: {validity}", level=rr.TextLogLevel.WARN
                ),
                static=True,
            )
    rec.log("/batch/runs", rr.TextDocument("\n".join(rows), media_type=rr.MediaType.MARKDOWN), static=True)


def _log_eigenvalues(rec, results) -> None:
    import rerun as rr

    for run in [r for r in results.of("predict") if r.status == "completed"][:1]:
        arrays = run.arrays()
        if "eigenvalues" in arrays:
            values = arrays["eigenvalues"]
            clipped = values[np.abs(values.real) < 20]
            rec.log(
                "/eigenvalues/loci",
                rr.Points2D(np.column_stack([clipped.real, -clipped.imag]), radii=0.03),
                static=True,
            )
            rec.log(
                "/eigenvalues/axes",
                rr.LineStrips2D(
                    [[[0.0, 5.0], [0.0, -15.0]], [[-20.0, 0.0], [3.0, 0.0]]], labels=["Re = 0", "Im = 0"]
                ),
                static=True,
            )


def _bifurcation_speeds(results) -> tuple[float, float]:
    """The bifurcation diagram's speed span [m/s]: V_c - 10 to V_c + 8 (10 to 40 without V_c)."""
    for run in results.of("predict"):
        if run.status == "completed":
            critical = next(iter(run.document["predictions"].values()))["critical_speed_mps"]
            if critical is not None:
                return critical - 10.0, critical + 8.0
    return 10.0, 40.0


def _bifurcation_bounds(results):
    """The bifurcation view's initial bounds: the speed span, amplitudes 0 to 1 rad."""
    import rerun.blueprint as rrb

    low, high = _bifurcation_speeds(results)
    return rrb.VisualBounds2D(x_range=[low - 1.5, high], y_range=[-AMPLITUDE_SCALE * 1.05, 1.0])


def batch_blueprint(results):
    """(blueprint, origins of its views): the layout the viewer opens the batch recording with."""
    import rerun.blueprint as rrb

    simulations = [r for r in results.of("simulate") if sampled(r)]
    engines = list(dict.fromkeys(r.parameters["engine"] for r in simulations))
    first = simulations[0] if simulations else None
    vehicle_view = (
        rrb.Spatial2DView(
            origin=f"/vehicle/{first.parameters['engine']}/{_label(first)}", name=f"vehicle: {first.run_id}"
        )
        if first
        else rrb.TextDocumentView(origin="/inputs/scenario", name="scenario")
    )
    articulation = [
        rrb.TimeSeriesView(origin=f"/articulation/{e}", name=f"articulation, {e} [rad]") for e in engines
    ] or [rrb.TextDocumentView(origin="/inputs/vehicle", name="vehicle")]
    fig5_views = [
        rrb.TimeSeriesView(origin=f"/fig5/{e}", name=f"Fig. 5 cases, {e} [rad]")
        for e in dict.fromkeys(r.parameters["engine"] for r in results.of("fig5") if r.status == "completed")
    ]
    main = rrb.Horizontal(
        rrb.Vertical(
            vehicle_view,
            rrb.Spatial2DView(
                origin="/bifurcation",
                name="bifurcation: phi_1 amplitude over V (normal form grey/white, AUTO red, thresholds)",
                visual_bounds=_bifurcation_bounds(results),
            ),
        ),
        rrb.Vertical(*articulation),
        name="overview",
    )
    tabs = [main]
    if fig5_views:
        tabs.append(rrb.Vertical(*fig5_views, name="Fig. 5"))
    if any(r.status == "completed" for r in results.of("predict")):
        tabs.append(rrb.Spatial2DView(origin="/eigenvalues", name="eigenvalues: Re [1/s] vs Im [rad/s]"))
    tabs.append(
        rrb.Horizontal(
            rrb.TextDocumentView(origin="/batch/runs", name="runs: status and model's range"),
            rrb.TextLogView(origin="/batch/outside_range", name="outside the model's range"),
            name="runs",
        )
    )
    tabs.append(
        rrb.Horizontal(
            rrb.TextDocumentView(origin="/inputs/scenario", name="scenario"),
            rrb.TextDocumentView(origin="/inputs/vehicle", name="vehicle"),
            name="inputs",
        )
    )
    blueprint = rrb.Blueprint(rrb.Tabs(*tabs), collapse_panels=True)
    origins = [view.origin for view in _views(blueprint.root_container)]
    return blueprint, origins


def _views(container):
    """Every view in a blueprint container tree."""
    for item in container.contents:
        if hasattr(item, "contents") and not hasattr(item, "origin"):
            yield from _views(item)
        else:
            yield item


def write_batch_recording(results, path: str | Path) -> Path:
    """Write the batch's .rrd (see the module docstring) atomically and return its path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, lambda temporary: _write_batch_rrd(results, temporary))
    return path


def _write_batch_rrd(results, path: Path) -> None:
    """The batch's recording, complete in ``path`` when this returns."""
    import rerun as rr
    from combistab.scenarios._vehicle_file import vehicle_from_mapping

    vehicle_document = tomllib.loads(results.vehicle_text)
    rec = rr.RecordingStream("combistab", recording_id=f"batch-{results.name}")
    simulations = [r for r in results.of("simulate") if sampled(r)]
    blueprint, _ = batch_blueprint(results)
    rec.save(path, default_blueprint=blueprint)
    rec.log("/inputs/scenario", rr.TextDocument(results.scenario_text, media_type="text/plain"), static=True)
    rec.log("/inputs/vehicle", rr.TextDocument(results.vehicle_text, media_type="text/plain"), static=True)
    from combistab.reports._run_recording import log_run

    vehicles = {}
    for run in simulations:
        loading = tuple(run.parameters["loading"].items())
        if loading not in vehicles:
            from combistab.scenarios._key_paths import with_value

            document = vehicle_document
            for key, value in loading:
                document = with_value(document, key, value, source="vehicle.toml")
            vehicles[loading] = vehicle_from_mapping(document, source="vehicle.toml")
        arrays = run.arrays()
        result = _stored_result(run, arrays)
        engine, label = run.parameters["engine"], _label(run)
        if "predicted_envelope" in arrays and len(result.t):
            times = [rr.TimeColumn("sim_time", duration=result.t)]
            for sign, suffix in ((1, "plus"), (-1, "minus")):
                rec.send_columns(
                    f"/articulation/{engine}/{label}/linear_envelope_{suffix}",
                    indexes=times,
                    columns=rr.Scalars.columns(scalars=sign * arrays["predicted_envelope"]),
                )
        log_run(
            rec,
            vehicles[loading],
            result,
            run.document["tyres"],
            signals=f"/runs/{engine}/{label}",
            top_view=f"/vehicle/{engine}/{label}",
            articulation=f"/articulation/{engine}/{label}",
        )
    for run in results.of("fig5"):
        if run.status == "completed" and _fig5_cases(run):
            _log_fig5(rec, run)
    _log_runs(rec, results)
    _log_bifurcation(rec, results)
    _log_eigenvalues(rec, results)
    rec.flush()
    rec.disconnect()
