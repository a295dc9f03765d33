"""The ``combistab`` command line: one program, one subcommand per job.

Exit codes: 0 success, 2 invalid input (the message only, no traceback), 1 internal error.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
import threading
import traceback
from collections.abc import Sequence

from ._bundled import bundled_vehicles
from ._cli_arguments import disturbed_state, finite_number, output_file, output_folder, speed_range_option
from ._cli_batch import EXIT_INTERNAL_ERROR, EXIT_INTERRUPTED, EXIT_INVALID_INPUT, EXIT_OK, add_batch_parsers
from ._cli_cycles import add_cycles_parser
from ._cli_export import add_export_parser
from ._cli_lateral import add_lateral_parser
from ._json_output import json_text, write_atomic
from ._loads_report import loads_document, loads_table
from ._problems import InputFileError, InvalidInputError
from ._scenario import package_version
from ._static_loads import static_loads
from ._vehicle_file import load_vehicle


def _validate(args: argparse.Namespace) -> int:
    failed = False
    for path in args.files:
        try:
            vehicle = load_vehicle(path)
        except InputFileError as error:
            failed = True
            print(error, file=sys.stderr)
            continue
        axles = sum(len(unit.axles) for unit in vehicle.units)
        tyres = sum(axle.tyres for unit in vehicle.units for axle in unit.axles)
        weight = static_loads(vehicle).total_axle_load_N
        print(
            f"{path}: ok: {vehicle.name!r}, {len(vehicle.units)} units, {axles} axles, "
            f"{tyres} tyres, {vehicle.mass_kg:.0f} kg ({weight / 1e3:.2f} kN)"
        )
    return EXIT_INVALID_INPUT if failed else EXIT_OK


def _loads(args: argparse.Namespace) -> int:
    document = loads_document(load_vehicle(args.file))
    print(json_text(document, indent=2) if args.json else loads_table(document))
    return EXIT_OK


def _copy_following_umask(source, target) -> None:
    """Copy ``source`` to ``target`` atomically with the mode a new file gets (0666 less the
    umask; executable, e.g. a compiled model, where the umask allows), not the cache's mode."""
    import os
    import shutil
    import stat

    write_atomic(target, lambda temporary: shutil.copyfile(source, temporary))
    if os.stat(source).st_mode & 0o111:
        mode = stat.S_IMODE(os.stat(target).st_mode)
        os.chmod(target, mode | (mode & 0o444) >> 2)


def _derive(args: argparse.Namespace) -> int:
    from pathlib import Path

    from combistab.derive import derive

    default_out = Path("reports") / "derive" / f"{Path(args.file).stem}-order{args.order}"
    out = output_folder("--out", args.out or str(default_out))
    vehicle = load_vehicle(args.file)
    derivation = derive(vehicle, order=args.order, use_cache=not args.no_cache)
    out.mkdir(parents=True, exist_ok=True)
    for path in sorted(derivation.directory.iterdir()):
        if path.is_file():
            _copy_following_umask(path, out / path.name)
    stats = derivation.stats
    summary = {
        "vehicle": vehicle.name,
        "order": args.order,
        "states": list(derivation.states),
        "parameters": list(derivation.parameters),
        "out": str(out),
        "cache_hit": derivation.cache_hit,
        "seconds": derivation.seconds,
        "terms_per_equation": dict(zip(derivation.states, stats.terms_per_equation, strict=True)),
        "coefficient_operations": stats.coefficient_operations,
        "definition_operations": stats.definition_operations,
        "generated_parameters": stats.generated_parameters,
        "cold_derivation": {
            "kane_seconds": stats.kane_seconds,
            "truncation_seconds": stats.truncation_seconds,
            "codegen_seconds": stats.codegen_seconds,
            "total_seconds": stats.total_seconds,
            "peak_memory_mib": stats.peak_memory_mib,
        },
    }
    if args.json:
        print(json_text(summary, indent=2))
        return EXIT_OK
    source = "loaded from the cache" if derivation.cache_hit else "derived"
    print(f"{vehicle.name}: order {args.order}, {source} in {derivation.seconds:.2f} s -> {out}/")
    print(f"  states y = ({', '.join(derivation.states)})")
    terms = ", ".join(f"{s} {n}" for s, n in summary["terms_per_equation"].items())
    print(f"  terms per equation: {terms}")
    print(
        f"  operations: {stats.coefficient_operations} in the coefficients + "
        f"{stats.definition_operations} in {stats.generated_parameters} generated parameters p_i "
        f"= {stats.total_operations}"
    )
    print(
        f"  cold derivation: Kane {stats.kane_seconds:.2f} s, truncation {stats.truncation_seconds:.2f} s, "
        f"code and text {stats.codegen_seconds:.2f} s, total {stats.total_seconds:.2f} s, "
        f"peak memory {stats.peak_memory_mib:.0f} MiB"
    )
    print("  files: " + ", ".join(sorted(p.name for p in out.iterdir())))
    return EXIT_OK


def _prediction_lines(prediction) -> list[str]:
    c = prediction.critical
    low, high = c.speed_range_mps
    if c.speed_mps is None and c.unstable_at_lowest_speed:
        return [
            f"{prediction.vehicle}: unstable ({c.instability}) over the whole range {low:g} to {high:g} m/s"
        ]
    if c.speed_mps is None:
        return [f"{prediction.vehicle}: stable from {low:g} to {high:g} m/s (order {prediction.order})"]
    lines = [
        f"{prediction.vehicle} (order {prediction.order}): {c.instability} at V_c = {c.speed_mps:.6f} m/s "
        f"({c.speed_mps * 3.6:.2f} km/h)"
        + (
            f", omega = {c.frequency_rad_s:.5f} rad/s ({c.frequency_rad_s / (2 * 3.141592653589793):.4f} Hz)"
            if c.frequency_rad_s
            else ""
        ),
        f"  growth slope d sigma/dV = {c.growth_slope_per_m:.6g} 1/m",
    ]
    nf = prediction.normal_form
    if nf is None:
        return lines
    lines.append(f"  Hopf bifurcation: {prediction.kind}; K3 = {nf.K3:.6g} 1/s, l1 = K3/omega = {nf.l1:.6g}")
    kappa = prediction.amplitude_coefficients
    if kappa:
        side = "below" if (nf.K3 * c.growth_slope_per_m > 0) else "above"
        stability = "unstable" if side == "below" else "stable"
        lines.append(
            f"  {stability} limit cycle {side} V_c, amplitude = kappa * sqrt(|V - V_c|) [rad, V in m/s]:"
        )
        phases = prediction.phases
        for name, k in kappa.items():
            lines.append(f"    {name:<14} kappa = {k:.6g} rad/sqrt(m/s), phase {phases[name]:+.4f} rad")
    if prediction.order >= 5:
        lines.append(f"  K5 = {nf.K5:.6g} 1/s, l2 = {nf.l2:.6g}")
        fold = prediction.fold
        if fold:
            amplitudes = ", ".join(f"{n} {a:.4g} rad" for n, a in fold[1].items())
            lines.append(f"  fold of limit cycles at V_n = {fold[0]:.6f} m/s: {amplitudes}")
        else:
            lines.append("  no fold of limit cycles (K3 and K5 have the same sign)")
    return lines


def _predict(args: argparse.Namespace) -> int:
    from combistab.derive import predict
    from combistab.derive._loading_sweep import LoadingSweep, parse_sweep

    speed_range = speed_range_option(args.speed_range)
    if args.sweep is None:
        from combistab.engines import prediction_validity, prediction_validity_lines

        prediction = predict(load_vehicle(args.file), order=args.order, speed_range_mps=speed_range)
        validity = prediction_validity(prediction)
        print(
            json_text(prediction.document() | {"validity": validity}, indent=2)
            if args.json
            else "\n".join(_prediction_lines(prediction) + prediction_validity_lines(validity))
        )
        return EXIT_OK
    key, values = parse_sweep(args.sweep)
    sweep = LoadingSweep(args.file, key, order=args.order, speed_range_mps=speed_range)
    points = sweep.sweep(values)
    gh = sweep.generalized_hopf(points)
    if args.json:
        document = {
            "vehicle": points[0].prediction.vehicle,
            "order": args.order,
            "key": key,
            "points": [{"value": p.value, **p.prediction.document()} for p in points],
            "generalized_hopf": None
            if gh is None
            else {
                "value": gh.value,
                "critical_speed_mps": gh.critical_speed_mps,
                "dK3_dd": gh.dK3_dd,
                "K5": gh.K5,
            },
        }
        print(json_text(document, indent=2))
        return EXIT_OK
    print(f"{points[0].prediction.vehicle}: stability boundary over {key} (order {args.order})")
    header = (
        f"{key:>20} {'V_c m/s':>12} {'omega rad/s':>12} {'K3 1/s':>12}"
        + (f" {'K5 1/s':>12}" if args.order >= 5 else "")
        + "  kind"
    )
    print(header)
    for p in points:
        c, nf = p.prediction.critical, p.prediction.normal_form
        speed = f"{c.speed_mps:12.6f}" if c.speed_mps is not None else f"{'stable':>12}"
        omega = f"{c.frequency_rad_s:12.6f}" if c.frequency_rad_s is not None else f"{'-':>12}"
        k3 = f"{nf.K3:12.5g}" if nf else f"{'-':>12}"
        k5 = (f" {nf.K5:12.5g}" if nf else f" {'-':>12}") if args.order >= 5 else ""
        print(f"{p.value:20.6g} {speed} {omega} {k3}{k5}  {p.prediction.kind or c.instability or '-'}")
    if gh is None:
        print("no generalized-Hopf point (K3 keeps its sign) in the range")
    else:
        print(
            f"generalized-Hopf point: {key} = d_0 = {gh.value:.8g} at V_c = {gh.critical_speed_mps:.6f} m/s; "
            f"nu2 = {gh.dK3_dd:.5g} * (d - d_0)" + (f"; K5 = {gh.K5:.5g}" if gh.K5 is not None else "")
        )
    return EXIT_OK


DISTURBANCE_HELP = (
    "initial state value, repeatable (e.g. phi_1=0.05, dphi_1=0.01, v=0.1); "
    "default dphi_1=0.01 (r=0.01 on a single unit)"
)
"""The help of ``--disturbance`` (``simulate``, ``export``)."""

SIMULATE_SAMPLE_STEP_S = 0.01
"""Spacing of the samples ``simulate`` returns, records and prints [s]."""
SIMULATE_SAMPLES = (10, 360_000)
"""Fewest and most samples of one ``simulate`` run: at least a few, and at most one hour
simulated (the arrays of a 3-unit run then take about 100 MB; 1e9 s asked for 745 GiB)."""


def _simulate_duration(duration: float) -> float:
    fewest, most = (n * SIMULATE_SAMPLE_STEP_S for n in SIMULATE_SAMPLES)
    why = f"{SIMULATE_SAMPLES[0]} to {SIMULATE_SAMPLES[1]} samples {SIMULATE_SAMPLE_STEP_S:g} s apart"
    return finite_number("--duration", duration, unit="s", at_least=fewest, at_most=most, why=why)


def _simulate(args: argparse.Namespace) -> int:
    import numpy as np
    from combistab.engines._engine import state_names

    # Every argument is checked before anything is built or run.
    _engine_class(args.engine)
    speed = finite_number("--speed", args.speed, unit="m/s", above=0.0)
    duration = _simulate_duration(args.duration)
    rrd = output_file("--rrd", args.rrd, sibling_suffix=".csv") if args.rrd else None
    png = output_file("--png", args.png) if args.png else None
    vehicle = load_vehicle(args.file)
    initial = disturbed_state(args.disturbance, state_names(len(vehicle.units)))
    engine = _engine(args.engine, vehicle)
    result = engine.run(speed, initial, duration, sample_step=SIMULATE_SAMPLE_STEP_S)
    written = []
    if rrd:
        from combistab.reports import write_run_recording

        written = list(write_run_recording(vehicle, result, rrd, engine.vehicle_tyres()))
    if png:
        from combistab.reports import run_plot

        written.append(run_plot(vehicle, result, png, engine.vehicle_tyres()))
    # The articulation angles, or a single unit's lateral velocity and yaw rate; none without samples.
    shown = [n for n in engine.state_names if n.startswith("phi_")] or list(engine.state_names)
    peaks = {name: float(np.max(np.abs(result.state(name)))) for name in shown if len(result.t)}
    if args.json:
        document = (
            {"vehicle": vehicle.name}
            | result.summary()
            | {
                "t": result.t.tolist(),
                "x": result.x.tolist(),
                "max_articulation_rad": {n: v for n, v in peaks.items() if n.startswith("phi_")},
                "written": [str(p) for p in written],
            }
        )
        print(json_text(document, indent=None))
    else:
        print(
            f"{vehicle.name}: {result.engine} at {result.speed_mps:g} m/s for {args.duration:g} s: "
            f"{result.status.value}"
        )
        cost = ", ".join(
            f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}" for k, v in result.cost.items()
        )
        print(f"  {result.message}; {result.wall_seconds:.3f} s wall; cost: {cost}")
        for name, peak in peaks.items():
            unit = "m/s" if name == "v" else "rad/s" if name == "r" else "rad"
            print(f"  max |{name}| = {peak:.6g} {unit}, final {result.state(name)[-1]:+.6g} {unit}")
        if result.validity is not None and result.validity.text():
            print(f"  {result.validity.text()}")
        for path in written:
            print(f"  wrote {path}")
    # A diverged or timed-out run is a result, not an error; an integrator failure is one.
    return EXIT_INTERNAL_ERROR if result.status.value == "failed" else EXIT_OK


def _engine_class(name: str):
    from combistab.engines._registry import engine_class

    try:
        return engine_class(name)
    except ValueError as error:
        raise InvalidInputError(f"--engine {name}: {error}") from None


def _engine(name: str, vehicle):
    from combistab.engines import make_engine

    try:
        return make_engine(name, vehicle)
    except ValueError as error:
        raise InvalidInputError(f"--engine {name}: {error}") from None


def _search_budget(option: str, value: float) -> float:
    return finite_number(option, value, unit="s", above=0.0)


def _onset(args: argparse.Namespace) -> int:
    from combistab.engines import SearchFailed

    from ._onset_study import ONSET_DURATION_RANGE_S, OnsetNotApplicable, onset_study

    _engine_class(args.engine)
    budget = _search_budget("--budget", args.budget)
    kick = finite_number("--kick", args.kick, unit="rad/s", above=0.0, at_most=1.0, why="a small disturbance")
    low, high = ONSET_DURATION_RANGE_S
    duration = (
        None
        if args.duration is None
        else finite_number(
            "--duration",
            args.duration,
            unit="s",
            above=low,
            at_most=high,
            why="the first 10 s are a transient",
        )
    )
    vehicle = load_vehicle(args.file)
    try:
        study = onset_study(vehicle, args.engine, kick=kick, duration_s=duration, budget_s=budget)
    except OnsetNotApplicable as reason:
        if not reason.stable:
            raise InvalidInputError(str(reason)) from None
        # Stability is the good outcome: nothing to look for is an answer, not an error.
        print(
            json_text({"vehicle": vehicle.name, "onset_speed_mps": None, "reason": str(reason)}, indent=2)
            if args.json
            else f"{vehicle.name}: {reason}"
        )
        return EXIT_OK
    except SearchFailed as error:  # no answer: the message says what to change
        print(f"{vehicle.name}: {args.engine} onset: no answer: {error}", file=sys.stderr)
        return EXIT_INTERNAL_ERROR
    onset, predicted = study.onset, study.predicted_speed_mps
    document = {"vehicle": vehicle.name} | study.document()
    if args.json:
        print(json_text(document, indent=2))
    else:
        print(
            f"{vehicle.name}: {onset.engine} onset at {onset.onset_speed_mps:.6f} "
            f"+- {onset.uncertainty_mps:.2g} m/s; "
            f"predicted V_c = {predicted:.6f} m/s ({study.instability}); "
            f"relative difference {document['relative_difference']:+.2e}"
        )
        print(
            f"  {onset.method} fit; kick {onset.kick_state} = {onset.kick:g}; runs of {onset.duration_s:g} s"
        )
        for v, s in onset.samples:
            print(f"  sigma({v:.6f} m/s) = {s:+.6e} 1/s")
    return EXIT_OK


def _fig5_engines(text: str) -> tuple[str, ...]:
    """``--engines`` as names: known engines, each once."""
    from combistab.engines._registry import engine_class

    names = tuple(text.split(","))
    for name in names:
        try:
            engine_class(name)
        except ValueError as error:
            raise InvalidInputError(f"--engines {text}: {error}") from None
    if len(set(names)) != len(names):
        raise InvalidInputError(f"--engines {text}: each engine may be named once")
    return names


def _fig5(args: argparse.Namespace) -> int:
    from ._fig5 import COMPLETED, FIG5_DURATION_RANGE_S, Fig5NotApplicable, fig5, fig5_advice, fig5_lines

    # Every argument is checked before any work; V_c + lambda > 0 once V_c is known (in fig5).
    engines = _fig5_engines(args.engines)
    budget = _search_budget("--budget", args.budget)
    lambda_mps = finite_number(
        "--lambda", args.lambda_mps, unit="m/s", below=0.0, why="V = V_c + lambda, the stable side of V_c"
    )
    low, high = FIG5_DURATION_RANGE_S
    duration = finite_number(
        "--duration",
        args.duration,
        unit="s",
        above=low,
        at_most=high,
        why="peaks in the first 5 s are ignored and a run must leave the cycle's neighbourhood",
    )
    vehicle = load_vehicle(args.file)
    try:
        result = fig5(vehicle, lambda_mps=lambda_mps, engines=engines, duration_s=duration, budget_s=budget)
    except Fig5NotApplicable as reason:  # nothing to bisect (the vehicle, or V_c + lambda)
        prefix = f"--lambda {lambda_mps:g}: " if reason.key == "lambda_mps" else ""
        raise InvalidInputError(prefix + str(reason)) from None
    if args.json:
        print(json_text(result.document(), indent=2))
    else:
        print("\n".join(fig5_lines(result)))
    # A failed, timed-out or unconverged engine is in the output; without an answer, exit 1.
    unanswered = [e for e in result.engines if e.status != COMPLETED]
    for e in unanswered:
        advice = fig5_advice(
            e,
            budget=f"--budget (now {budget:g} s)",
            duration=f"--duration (now {duration:g} s)",
            lambda_=f"--lambda (now {lambda_mps:g} m/s)",
        )
        print(
            f"{vehicle.name}: {e.engine} fig5: no answer: {e.status}: {e.message}"
            + (f"; {advice}" if advice else ""),
            file=sys.stderr,
        )
    return EXIT_INTERNAL_ERROR if unanswered else EXIT_OK


def _vehicles(args: argparse.Namespace) -> int:
    for stem, path in bundled_vehicles().items():
        print(f"{stem}\t{path}")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    parser = argparse.ArgumentParser(
        prog="combistab",
        description="Straight-line stability of combination vehicles: derivation, predictions, "
        "simulations and continuation, cross-validated.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {package_version()}")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    validate = commands.add_parser("validate", help="check vehicle files against the format")
    validate.add_argument("files", nargs="+", metavar="FILE", help="vehicle files (TOML)")
    validate.set_defaults(run=_validate)

    loads = commands.add_parser("loads", help="static axle, wheel and tyre loads and tyre parameters")
    loads.add_argument("file", metavar="FILE", help="vehicle file (TOML)")
    loads.add_argument("--json", action="store_true", help="print the JSON document instead of a table")
    loads.set_defaults(run=_loads)

    derive = commands.add_parser(
        "derive", help="Kane equations, the truncated 3rd/5th-order form, generated code (cached)"
    )
    derive.add_argument("file", metavar="VEHICLE", help="vehicle file (TOML)")
    derive.add_argument("--order", type=int, choices=(3, 5), default=3, help="truncation order (default 3)")
    derive.add_argument(
        "--out", metavar="DIR", help="output folder (default reports/derive/<vehicle>-order<N>)"
    )
    derive.add_argument(
        "--no-cache",
        action="store_true",
        help="derive cold, ignoring the cache (a complete cached copy is kept: others may be reading it)",
    )
    derive.add_argument("--json", action="store_true", help="print the summary as JSON")
    derive.set_defaults(run=_derive)

    predict = commands.add_parser(
        "predict", help="critical speed, Lyapunov coefficients, limit-cycle amplitudes"
    )
    predict.add_argument("file", metavar="VEHICLE", help="vehicle file (TOML)")
    predict.add_argument("--order", type=int, choices=(3, 5), default=3, help="truncation order (default 3)")
    predict.add_argument(
        "--speed-range", default="1:60", metavar="LOW:HIGH", help="searched speeds, m/s (default 1:60)"
    )
    predict.add_argument(
        "--sweep", metavar="KEY=START:STOP:N", help="vary a numeric key: stability boundary and K3"
    )
    predict.add_argument("--json", action="store_true", help="print the JSON document")
    predict.set_defaults(run=_predict)

    simulate = commands.add_parser("simulate", help="one time-domain run in an engine")
    simulate.add_argument("file", metavar="VEHICLE", help="vehicle file (TOML)")
    simulate.add_argument("--engine", default="native", help="engine name (default native)")
    simulate.add_argument("--speed", type=float, required=True, help="forward speed [m/s]")
    simulate.add_argument(
        "--duration",
        type=float,
        default=60.0,
        help=f"simulated time [s], {SIMULATE_SAMPLES[0] * SIMULATE_SAMPLE_STEP_S:g} to "
        f"{SIMULATE_SAMPLES[1] * SIMULATE_SAMPLE_STEP_S:g} (default 60)",
    )
    simulate.add_argument(
        "--disturbance",
        action="append",
        metavar="STATE=VALUE",
        help=DISTURBANCE_HELP,
    )
    simulate.add_argument("--json", action="store_true", help="print the run as JSON")
    simulate.add_argument(
        "--rrd",
        metavar="FILE",
        help="write a rerun recording of the run to FILE, and its numbers beside it as CSV: FILE with "
        "its suffix replaced by .csv (run.rrd -> run.csv), one row per sample, columns with units: "
        "t_s, phi_1_rad.., v_mps, r_radps, dphi_1_radps.., tyre_force_<wheel>_N, "
        "slip_angle_<wheel>_rad, drive_force_N",
    )
    simulate.add_argument(
        "--png", metavar="FILE", help="plot the run to FILE (PNG): angles, v, rates, tyre forces over time"
    )
    simulate.set_defaults(run=_simulate)

    onset = commands.add_parser("onset", help="simulated onset speed (growth rate of small disturbances = 0)")
    onset.add_argument("file", metavar="VEHICLE", help="vehicle file (TOML)")
    onset.add_argument("--engine", default="native", help="engine name (default native)")
    onset.add_argument(
        "--kick",
        type=float,
        default=1e-4,
        help="initial value of the first rate state (dphi_1, or r) [rad/s] (default 1e-4)",
    )
    onset.add_argument(
        "--duration",
        type=float,
        default=None,
        help="length of each run [s] (default 60, longer for a slow flutter: 10 s + 8 periods)",
    )
    onset.add_argument(
        "--budget", type=float, default=600.0, help="wall-clock budget of the whole search [s] (default 600)"
    )
    onset.add_argument("--json", action="store_true", help="print the JSON document")
    onset.set_defaults(run=_onset)

    figure5 = commands.add_parser(
        "fig5", help="Fig. 5 cases: disturbance threshold below V_c per engine vs the predicted cycle"
    )
    figure5.add_argument("file", metavar="VEHICLE", help="vehicle file (TOML)")
    figure5.add_argument(
        "--lambda",
        dest="lambda_mps",
        type=float,
        default=-2.0,
        help="V - V_c [m/s], < 0 and > -V_c (default -2)",
    )
    figure5.add_argument(
        "--engines",
        default="native,exudyn,mujoco",
        help="comma-separated engines (default native,exudyn,mujoco)",
    )
    figure5.add_argument(
        "--duration", type=float, default=120.0, help="length of each run [s], > 20 and <= 3600 (default 120)"
    )
    figure5.add_argument(
        "--budget",
        type=float,
        default=900.0,
        help="wall-clock budget of each engine's bisection and cases [s] (default 900)",
    )
    figure5.add_argument("--json", action="store_true", help="print the JSON document")
    figure5.set_defaults(run=_fig5)

    add_cycles_parser(commands)
    add_export_parser(commands, DISTURBANCE_HELP)
    add_lateral_parser(commands)
    add_batch_parsers(commands)

    vehicles = commands.add_parser("vehicles", help="list the bundled vehicle files and their paths")
    vehicles.set_defaults(run=_vehicles)
    return parser


EXIT_TERMINATED = 128 + signal.SIGTERM
"""SIGTERM: 143, as shells report it."""


@contextlib.contextmanager
def _sigterm_as_interrupt(terminated: list[bool]):
    """While the block runs, SIGTERM stops the command the way Ctrl-C does (every ``finally``
    runs: AUTO killed, temporary folders removed, finished batch runs kept) and is noted in
    ``terminated``; a second SIGTERM during the cleanup is ignored. The previous handler is
    restored after. Through the current SIGINT handler, so that an engine that guards its runs
    against interrupts (Exudyn turns an exception in a user function into a solver failure)
    guards them against SIGTERM too."""
    if threading.current_thread() is not threading.main_thread():  # signals go to the main thread
        yield
        return

    def on_sigterm(signum, frame) -> None:
        if terminated:
            return
        terminated.append(True)
        interrupt = signal.getsignal(signal.SIGINT)
        if not callable(interrupt):
            raise KeyboardInterrupt
        interrupt(signal.SIGINT, frame)

    previous = signal.signal(signal.SIGTERM, on_sigterm)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code (the console script exits with it)."""
    parser = build_parser()
    args = parser.parse_args(argv)  # exits 2 itself on bad arguments
    terminated: list[bool] = []
    try:
        with _sigterm_as_interrupt(terminated):
            return args.run(args)
    except InvalidInputError as error:
        print(error, file=sys.stderr)
        return EXIT_INVALID_INPUT
    except KeyboardInterrupt:  # an interrupt is not a failure: nothing more is stored, exit 130
        if terminated:  # SIGTERM: the same, exit 143
            print("combistab: terminated (SIGTERM)", file=sys.stderr)
            return EXIT_TERMINATED
        print("combistab: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as error:  # noqa: BLE001 - the CLI's last line of defence: report, exit 1
        # Imported here, on the error path only: derive/ loads SymPy (1.3 s), which most
        # commands never need.
        from combistab.derive import CompilationError

        if isinstance(error, CompilationError):  # no C compiler, or it failed: the message says
            print(f"combistab: {error}", file=sys.stderr)
            return EXIT_INTERNAL_ERROR
        print("combistab: internal error (please report it with the traceback below)", file=sys.stderr)
        traceback.print_exc()
        return EXIT_INTERNAL_ERROR


if __name__ == "__main__":
    sys.exit(main())
