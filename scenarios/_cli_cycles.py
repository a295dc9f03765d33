"""``combistab cycles``: limit cycles of a vehicle by AUTO-07p continuation (Hopf points, the cycle
branch with period, stability and amplitudes, folds), optionally checked by shooting.

Register with :func:`add_cycles_parser` on the CLI's subparsers. Exit codes are the CLI's: 0 when
AUTO ran and exited 0 (and, with ``--shooting``, every shooting solve converged), 2 for invalid
input (a bad vehicle file or ``--speed-range``), 1 when AUTO-07p is missing (the message says how
to install it), when AUTO itself exited non-zero or was killed at its output cap (the output is
still printed, the reason in "branch end") or a shooting solve failed; 130 on Ctrl-C. AUTO's
temporary folder is removed in every case unless ``--keep-auto-files``.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from ._cli_arguments import speed_range_option
from ._cli_batch import EXIT_INTERNAL_ERROR, EXIT_OK
from ._json_output import json_text
from ._vehicle_file import load_vehicle


def add_cycles_parser(commands) -> argparse.ArgumentParser:
    """Add the ``cycles`` subcommand to ``commands`` (an ``add_subparsers()`` object)."""
    from combistab.engines._auto import AUTO_DIR as DEFAULT_AUTO_DIR

    cycles = commands.add_parser(
        "cycles", help="AUTO-07p continuation: Hopf points, the limit-cycle branch, folds of cycles"
    )
    cycles.add_argument("file", metavar="VEHICLE", help="vehicle file (TOML)")
    cycles.add_argument(
        "--speed-range", default="1:60", metavar="LOW:HIGH", help="continued speeds, m/s (default 1:60)"
    )
    cycles.add_argument(
        "--shooting",
        action="store_true",
        help="also find three cycles of the branch by shooting on the native equations (a second truth)",
    )
    cycles.add_argument(
        "--auto-dir",
        default=DEFAULT_AUTO_DIR,
        metavar="DIR",
        help=f"AUTO-07p's folder (default {DEFAULT_AUTO_DIR})",
    )
    cycles.add_argument(
        "--keep-auto-files",
        action="store_true",
        help="keep AUTO's temporary working folder (model, constants, output; removed by default, "
        "also after a failure or Ctrl-C) and print its path",
    )
    cycles.add_argument("--json", action="store_true", help="print the JSON document")
    cycles.set_defaults(run=run_cycles)
    return cycles


def _shooting_lines(comparisons) -> list[str]:
    lines = ["  shooting on the native equations (Poincare section phi_1 = 0, Newton), vs AUTO:"]
    for c in comparisons:
        amplitudes = ", ".join(f"{name} {d:+.2e}" for name, d in c.amplitude_relative_difference.items())
        lines.append(
            f"    V = {c.speed_mps:.6f} m/s: period {c.shooting_period_s:.9f} s "
            f"({c.period_relative_difference:+.2e}); amplitude {amplitudes} (relative, AUTO - shooting)"
        )
    return lines


def run_cycles(args: argparse.Namespace) -> int:
    """The ``cycles`` handler: load the vehicle, continue, print text or JSON; returns the exit code."""
    from combistab.engines import continuation, shooting_check
    from combistab.engines._auto import AutoNotInstalledError, find_auto
    from combistab.engines._shooting import ShootingError

    speed_range = speed_range_option(args.speed_range)
    vehicle = load_vehicle(args.file)
    if len(vehicle.units) < 2:  # a rigid vehicle: lateral/yaw modes only, no cycle to continue
        from ._problems import InvalidInputError

        raise InvalidInputError(
            f"{args.file}: no Hopf point: a single unit has no articulation angle (its critical mode, if "
            "any, is a divergence): nothing to continue"
        )
    try:
        find_auto(args.auto_dir)
    except AutoNotInstalledError as error:
        print(f"combistab cycles: {error}", file=sys.stderr)
        return EXIT_INTERNAL_ERROR
    result = continuation(
        vehicle, speed_range_mps=speed_range, auto_dir=args.auto_dir, keep_directory=args.keep_auto_files
    )
    comparisons, shooting_error = (), None
    if args.shooting and result.branch is not None:
        try:
            comparisons = shooting_check(result, vehicle)
        except ShootingError as error:
            shooting_error = str(error)
    if args.json:
        document = result.document()
        if args.shooting:
            document["shooting"] = [c.document() for c in comparisons]
            document["shooting_error"] = shooting_error
        print(json_text(document, indent=2))
    else:
        lines = cycles_lines(result)
        if comparisons:
            lines += _shooting_lines(comparisons)
        if shooting_error:
            lines.append(f"  shooting failed: {shooting_error}")
        print("\n".join(lines))
    # AUTO's failure is recorded in the output; the exit code says that something failed.
    return EXIT_INTERNAL_ERROR if result.exit_status != 0 or shooting_error else EXIT_OK


def cycles_lines(result, *, max_rows: int = 24) -> list[str]:
    """The continuation as text: Hopf points, a table of the branch (at most ``max_rows`` rows,
    evenly picked, always with the first and last point), folds, how the branch ended."""
    from combistab.engines import branch_problems  # engines load only for the commands that run them

    low, high = result.speed_range_mps
    lines = [
        f"{result.vehicle}: AUTO-07p continuation over V = {low:g} to {high:g} m/s "
        f"(AUTO exit status {result.exit_status}; {result.wall_seconds:.2f} s, "
        f"of which compiling {result.compile_seconds:.2f} s)"
    ]
    if not result.hopf_points and result.runs and result.runs[0].exit_status != 0:
        lines.append(f"  Hopf points unknown: {result.branch_end}")
    elif not result.hopf_points:
        lines.append("  no Hopf point on the straight line in the speed range")
    for h in result.hopf_points:
        change = {"lost": "loses", "gained": "regains", "unchanged": "keeps"}[h.stability]
        lines.append(
            f"  Hopf point at V = {h.speed_mps:.6f} m/s ({h.speed_mps * 3.6:.2f} km/h), "
            f"omega = {h.frequency_rad_s:.5f} rad/s: the straight line {change} its stability"
        )
    branch = result.branch
    if branch is not None:
        n = len(branch.speed_mps)
        lines.append(
            f"  limit cycles from the Hopf point at {result.hopf_points[0].speed_mps:.6f} m/s: {n} points, "
            f"V from {branch.speed_mps.min():.6f} to {branch.speed_mps.max():.6f} m/s"
        )
        header = f"    {'V m/s':>11} {'period s':>10} {'stable':>7}" + "".join(
            f" {name + ' rad':>16}" for name in result.unit_names
        )
        lines.append(header + "  model's range")
        rows = sorted(set(np.linspace(0, n - 1, min(n, max_rows)).round().astype(int).tolist()))
        inside = branch.within_range
        for k in rows:
            amplitudes = "".join(f" {branch.amplitude_rad[name][k]:16.6f}" for name in result.unit_names)
            lines.append(
                f"    {branch.speed_mps[k]:11.6f} {branch.period_s[k]:10.6f} "
                f"{'yes' if branch.stable[k] else 'no':>7}{amplitudes}  "
                + ("inside" if inside[k] else "OUTSIDE")
            )
        validity = result.validity()
        if validity["points_outside_range"]:
            why = branch_problems(validity)
            lines.append(
                f"  WARNING: {validity['points_outside_range']} of {n} cycles "
                f"({validity['stable_points_outside_range']} of them stable) are outside the model's range: "
                + "; ".join(why)
                + (f"; not checked: {validity['not_checked']}" if validity["not_checked"] else "")
            )
    if branch is not None and not result.folds:
        lines.append("  no fold of limit cycles on the branch")
    for f in result.folds:
        amplitudes = ", ".join(f"{name} {a:.6f} rad" for name, a in f.amplitude_rad.items())
        outside = f.validity.text()
        lines.append(
            f"  fold of limit cycles (LP) at V_n = {f.speed_mps:.6f} m/s, "
            f"period {f.period_s:.6f} s: {amplitudes}" + (f"; {outside}" if outside else "")
        )
    for speed in result.unlocated_folds:
        lines.append(f"  WARNING: the branch turns near V = {speed:.6f} m/s without a fold located by AUTO")
    for kind, speed in result.secondary:
        name = {"PD": "period doubling", "TR": "torus (Neimark-Sacker)"}[kind]
        lines.append(f"  {name} bifurcation ({kind}) on the branch at V = {speed:.6f} m/s")
    lines.append(f"  branch end: {result.branch_end}")
    if result.working_directory:
        lines.append(f"  AUTO's files kept in {result.working_directory}")
    return lines
