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


def _derive(args: argparse.Namespace) -> int:
    import shutil
    from pathlib import Path

    from combistab.derive import derive

    vehicle = load_vehicle(args.file)
    derivation = derive(vehicle, order=args.order, use_cache=not args.no_cache)
    out = (
        Path(args.out)
        if args.out
        else Path("reports") / "derive" / f"{Path(args.file).stem}-order{args.order}"
    )
    out.mkdir(parents=True, exist_ok=True)
    for path in sorted(derivation.directory.iterdir()):
        if path.is_file():
            shutil.copy2(path, out / path.name)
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
        print(json.dumps(summary, indent=2))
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

    derive = commands.add_parser(
        "derive", help="Kane equations, the truncated 3rd/5th-order form, generated code (cached)"
    )
    derive.add_argument("file", metavar="VEHICLE", help="vehicle file (TOML)")
    derive.add_argument("--order", type=int, choices=(3, 5), default=3, help="truncation order (default 3)")
    derive.add_argument(
        "--out", metavar="DIR", help="output folder (default reports/derive/<vehicle>-order<N>)"
    )
    derive.add_argument(
        "--no-cache", action="store_true", help="derive cold, ignoring (and refreshing) the cache"
    )
    derive.add_argument("--json", action="store_true", help="print the summary as JSON")
    derive.set_defaults(run=_derive)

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
