"""``combistab lateral``: the ISO 14791 / PBS lateral measures at one speed, predicted by the linear
model and measured in the engines (:mod:`._lateral_study`): the lateral modes (damping ratio,
frequency, shape per unit), the zero-damping speed, peak-ratio yaw damping after a pulse steer,
rearward amplification in a single sine steer (and the frequency response beside it), and
high-speed transient offtracking in a lane change.

Register with :func:`add_lateral_parser` on the CLI's subparsers. Exit codes are the CLI's: 0
when the analysis ran, 2 for invalid input (a bad vehicle file, speed, speed range or engine).
"""

from __future__ import annotations

import argparse

from ._cli_arguments import finite_number, speed_range_option
from ._cli_batch import EXIT_OK
from ._json_output import json_text
from ._problems import InvalidInputError
from ._scenario import LATERAL_ENGINES, LATERAL_MAX_SPEED_MPS, LATERAL_SPEED_RANGE_MPS
from ._vehicle_file import load_vehicle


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
        default=":".join(f"{v:g}" for v in LATERAL_SPEED_RANGE_MPS),
        metavar="LOW:HIGH",
        help="speeds searched for the zero-damping speed V_c, m/s (default 1:150, as a [lateral] study's)",
    )
    lateral.add_argument(
        "--engines",
        default=",".join(LATERAL_ENGINES),
        metavar="LIST",
        help=f"engines that measure (comma-separated, default {','.join(LATERAL_ENGINES)}; 'none' for the "
        "linear predictions alone)",
    )
    lateral.add_argument("--json", action="store_true", help="print the JSON document")
    lateral.set_defaults(run=run_lateral)
    return lateral


def _modes_lines(vehicle, document: dict, speed_range) -> list[str]:
    lines = []
    if not document["modes"]:
        lines.append("  no oscillatory mode (every eigenvalue of A(V) is real)")
    else:
        lines.append("  mode  frequency [Hz]  damping ratio  yaw-rate shape per unit (magnitude, phase)")
        for k, mode in enumerate(document["modes"], start=1):
            shape = ", ".join(
                f"{s['unit']} {s['yaw_rate_magnitude']:.3f} {s['phase_deg']:+.0f} deg" for s in mode["shape"]
            )
            lines.append(f"  {k:4d}  {mode['frequency_hz']:14.4f}  {mode['damping_ratio']:13.4f}  {shape}")
        lines.append(f"  least damping ratio: {document['damping_ratio_min']:.4f}")
    low, high = speed_range
    zero = document["zero_damping_speed_mps"]
    if zero is None:
        lines.append(f"  zero-damping speed: none between {low:g} and {high:g} m/s (no flutter there)")
    else:
        lines.append(f"  zero-damping speed (V_c): {zero:.6f} m/s ({3.6 * zero:.1f} km/h)")
    return lines


def lateral_lines(vehicle, document: dict, speed_range: tuple[float, float]) -> list[str]:
    """The human-readable report of ``combistab lateral``."""
    speed = document["speed_mps"]
    lines = [f"{vehicle.name} at {speed:g} m/s ({3.6 * speed:.1f} km/h)", "linear model:"]
    lines += _modes_lines(vehicle, document, speed_range)
    sources = list(document["yaw_damping"])
    width = max(len(name) for name in sources)

    def row(name, text):
        return f"  {name:<{width}}  {text}"

    manoeuvres = document["manoeuvres"]
    lines.append(f"yaw damping, peak ratio of each unit's yaw rate ({manoeuvres['pulse']['name']}):")
    for name in sources:
        measured = document["yaw_damping"][name]
        if measured is None:
            lines.append(row(name, "no result (see the notes below)"))
            continue
        units = ", ".join(
            f"{unit} {value:.4f}"
            + (" (one peak)" if measured["peaks"][unit]["rule"] == "single peak" else "")
            for unit, value in measured["per_unit"].items()
        )
        lines.append(row(name, f"{measured['damping_ratio']:.4f}  (per unit: {units})"))
    lines.append(
        "  the eigenvalue damping above and the peak ratio differ where several modes respond together"
    )
    ra, ra_yaw = document["rearward_amplification"], document["rearward_amplification_yaw_rate"]
    lines.append(
        f"rearward amplification ({manoeuvres['single_sine']['name']}): lateral acceleration, yaw rate"
    )
    for name in sources:
        value, yaw = ra[name], ra_yaw[name]
        lines.append(
            row(name, "no result (see the notes below)" if value is None else f"{value:.4f}  {yaw:.4f}")
        )
    frequencies, gains = (
        document["frequency_response"]["frequency_hz"],
        document["frequency_response"]["gain_ratio"],
    )
    k = max(range(len(gains)), key=gains.__getitem__)
    lines.append(
        f"  steady-state gain ratio (linear): largest {gains[k]:.4f} at {frequencies[k]:.2f} Hz over "
        f"{frequencies[0]:g}-{frequencies[-1]:g} Hz"
    )
    lane = manoeuvres["lane_change"]
    lines.append(
        f"high-speed transient offtracking [m] ({'no lane change' if lane is None else lane['name']}):"
    )
    for name in sources:
        value = document["offtracking_m"][name]
        lines.append(row(name, "no result (see the notes below)" if value is None else f"{value:.4f}"))
    agreement = [v for v in document["agreement"].values() if v is not None]
    if agreement:
        lines.append(f"engines agree to {max(agreement):.2g} (largest relative difference of any measure)")
    pbs = document["pbs"]
    damping = pbs["yaw_damping"]
    if damping["value"] is None:
        lines.append("PBS: yaw damping not measured (see the notes below)")
    else:
        verdict = "passes" if damping["passes"] else "fails"
        lines.append(
            f"PBS ({damping['from']}): yaw damping {damping['value']:.3f} {verdict} >= {damping['limit']:g} "
            f"({damping['note']})"
        )
    off = pbs["offtracking"]
    if off["value_m"] is None:
        lines.append("PBS: offtracking not measured (see the notes below)")
    else:
        level = "no level" if off["level"] is None else f"level {off['level']}"
        lines.append(f"PBS ({off['from']}): offtracking {off['value_m']:.3f} m: {level} ({off['note']})")
    lines.append(f"PBS: rearward amplification {pbs['rearward_amplification']}")
    lines += [f"note: {note}" for note in document["notes"]]
    return lines


def engine_names(text: str) -> list[str]:
    """The ``--engines`` list (InvalidInputError naming a name that is not a lateral engine)."""
    if text.strip() == "none":
        return []
    names = [name.strip() for name in text.split(",") if name.strip()]
    unknown = [name for name in names if name not in LATERAL_ENGINES]
    if unknown or not names:
        raise InvalidInputError(
            f"--engines {text}: must be a comma-separated list of {', '.join(LATERAL_ENGINES)}, or none"
        )
    return list(dict.fromkeys(names))


def run_lateral(args: argparse.Namespace) -> int:
    # imported here, not for a cycle: they load SymPy and the engines, which every other
    # command's start-up would pay for
    from combistab.engines import make_engine

    from ._lateral_study import lateral_study

    speed = finite_number("--speed", args.speed, unit="m/s", above=0.0)
    finite_number(
        "--speed", speed, unit="m/s", at_most=LATERAL_MAX_SPEED_MPS, why="far beyond any road vehicle"
    )
    speed_range = speed_range_option(args.speed_range)
    names = engine_names(args.engines)
    vehicle = load_vehicle(args.file)
    engines = [make_engine(name, vehicle) for name in names]
    document = lateral_study(vehicle, speed, engines=engines, speed_range_mps=speed_range).document
    if args.json:
        print(json_text(document))
    else:
        print("\n".join(lateral_lines(vehicle, document, speed_range)))
    return EXIT_OK
