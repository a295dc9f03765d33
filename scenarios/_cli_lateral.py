"""``combistab lateral``: the lateral modes at one speed (damping ratio, frequency, shape per unit)
and the zero-damping speed, as the linear model predicts them.

Register with :func:`add_lateral_parser` on the CLI's subparsers. Exit codes are the CLI's: 0
when the analysis ran, 2 for invalid input (a bad vehicle file, speed or speed range).

This is the linear side of ISO 14791 / performance-based-standard yaw damping; the measured
(peak-ratio) damping after a pulse steer, rearward amplification and offtracking need a steering
input in the engines, which the vehicle format and the engines do not have yet.
"""

from __future__ import annotations

import argparse

from ._cli_arguments import finite_number, speed_range_option
from ._cli_batch import EXIT_OK
from ._json_output import json_text
from ._vehicle_file import load_vehicle

MAX_SPEED_MPS = 1000.0
"""The highest ``--speed`` [m/s] taken (3600 km/h): A(V) is finite far beyond, but no road
vehicle's modes are asked for there."""

PBS_YAW_DAMPING_MIN = 0.15
"""PBS level for yaw damping at 100 km/h (``../shared/lateral-measures.md``); the standard
measures it by peak ratio after a pulse steer, not from eigenvalues."""


def add_lateral_parser(commands) -> argparse.ArgumentParser:
    """Add the ``lateral`` subcommand to ``commands`` (an ``add_subparsers()`` object)."""
    lateral = commands.add_parser(
        "lateral", help="lateral modes at one speed: damping ratio, frequency, shape; zero-damping speed"
    )
    lateral.add_argument("file", metavar="VEHICLE", help="vehicle file (TOML)")
    lateral.add_argument(
        "--speed", type=float, required=True, help="forward speed [m/s] (100 km/h = 27.78 m/s)"
    )
    lateral.add_argument(
        "--speed-range",
        default="1:60",
        metavar="LOW:HIGH",
        help="speeds searched for the zero-damping speed V_c, m/s (default 1:60)",
    )
    lateral.add_argument("--json", action="store_true", help="print the JSON document")
    lateral.set_defaults(run=run_lateral)
    return lateral


def lateral_document(vehicle, analysis) -> dict:
    """The JSON document of ``combistab lateral``."""
    names = [unit.name for unit in vehicle.units]
    return {
        "vehicle": vehicle.name,
        "speed_mps": analysis.speed_mps,
        "modes": [mode.document(names) for mode in analysis.modes],
        "damping_ratio_min": analysis.damping_ratio_min,
        "zero_damping_speed_mps": analysis.zero_damping_speed_mps,
    }


def lateral_lines(vehicle, analysis, speed_range: tuple[float, float]) -> list[str]:
    """The human-readable report of ``combistab lateral``."""
    speed = analysis.speed_mps
    lines = [f"{vehicle.name} at {speed:g} m/s ({3.6 * speed:.1f} km/h), linear model:"]
    if not analysis.modes:
        lines.append("  no oscillatory mode (every eigenvalue of A(V) is real)")
    else:
        lines.append("  mode  frequency [Hz]  damping ratio  yaw-rate shape per unit (magnitude, phase)")
        for k, mode in enumerate(analysis.modes, start=1):
            shape = ", ".join(
                f"{unit.name} {magnitude:.3f} {phase:+.0f} deg"
                for unit, (magnitude, phase) in zip(vehicle.units, mode.shape, strict=True)
            )
            lines.append(f"  {k:4d}  {mode.frequency_hz:14.4f}  {mode.damping_ratio:13.4f}  {shape}")
        lines.append(f"  least damping ratio: {analysis.damping_ratio_min:.4f}")
    low, high = speed_range
    if analysis.zero_damping_speed_mps is None:
        lines.append(f"  zero-damping speed: none between {low:g} and {high:g} m/s (no flutter there)")
    else:
        lines.append(
            f"  zero-damping speed (V_c): {analysis.zero_damping_speed_mps:.6f} m/s "
            f"({3.6 * analysis.zero_damping_speed_mps:.1f} km/h)"
        )
    lines += [
        f"  PBS asks for yaw damping >= {PBS_YAW_DAMPING_MIN:g} at 100 km/h, measured by peak ratio after a",
        "  pulse steer: not simulated yet; with close modes it can be a third lower than the damping above",
    ]
    return lines


def run_lateral(args: argparse.Namespace) -> int:
    from combistab.derive import vehicle_modal_analysis

    speed = finite_number("--speed", args.speed, unit="m/s", above=0.0)
    finite_number("--speed", speed, unit="m/s", at_most=MAX_SPEED_MPS, why="far beyond any road vehicle")
    speed_range = speed_range_option(args.speed_range)
    vehicle = load_vehicle(args.file)
    analysis = vehicle_modal_analysis(vehicle, speed, speed_range_mps=speed_range)
    if args.json:
        print(json_text(lateral_document(vehicle, analysis)))
    else:
        print("\n".join(lateral_lines(vehicle, analysis, speed_range)))
    return EXIT_OK
