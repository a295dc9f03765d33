"""The ``combistab`` command line: one program, one subcommand per job.

Exit codes: 0 success, 2 invalid input (the message only, no traceback), 1 internal error.
"""

from __future__ import annotations

import argparse
import json
import sys
import traceback
from collections.abc import Sequence
from importlib.metadata import PackageNotFoundError, version

from ._bundled import bundled_vehicles
from ._loads_report import loads_document, loads_table
from ._problems import InputFileError, InvalidInputError
from ._static_loads import static_loads
from ._vehicle_file import load_vehicle

EXIT_OK = 0
EXIT_INTERNAL_ERROR = 1
EXIT_INVALID_INPUT = 2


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
    print(json.dumps(document, indent=2) if args.json else loads_table(document))
    return EXIT_OK


def _vehicles(args: argparse.Namespace) -> int:
    for stem, path in bundled_vehicles().items():
        print(f"{stem}\t{path}")
    return EXIT_OK


def _package_version() -> str:
    try:
        return version("combistab")
    except PackageNotFoundError:  # running from a source tree that is not installed
        return "unknown"


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    parser = argparse.ArgumentParser(
        prog="combistab",
        description="Straight-line stability of combination vehicles: derivation, predictions, "
        "simulations and continuation, cross-validated.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_package_version()}")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    validate = commands.add_parser("validate", help="check vehicle files against the format")
    validate.add_argument("files", nargs="+", metavar="FILE", help="vehicle files (TOML)")
    validate.set_defaults(run=_validate)

    loads = commands.add_parser("loads", help="static axle, wheel and tyre loads and tyre parameters")
    loads.add_argument("file", metavar="FILE", help="vehicle file (TOML)")
    loads.add_argument("--json", action="store_true", help="print the JSON document instead of a table")
    loads.set_defaults(run=_loads)

    vehicles = commands.add_parser("vehicles", help="list the bundled vehicle files and their paths")
    vehicles.set_defaults(run=_vehicles)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code (the console script exits with it)."""
    parser = build_parser()
    args = parser.parse_args(argv)  # exits 2 itself on bad arguments
    try:
        return args.run(args)
    except InvalidInputError as error:
        print(error, file=sys.stderr)
        return EXIT_INVALID_INPUT
    except Exception:  # noqa: BLE001 - the CLI's last line of defence: report, exit 1
        print("combistab: internal error (please report it with the traceback below)", file=sys.stderr)
        traceback.print_exc()
        return EXIT_INTERNAL_ERROR


if __name__ == "__main__":
    sys.exit(main())
