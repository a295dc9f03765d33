"""``combistab export``: a vehicle as a self-contained engine model (MuJoCo: MJCF + plugin library).

Register with :func:`add_export_parser` on the CLI's subparsers. Exit codes are the CLI's: 0
when the files are written, 2 for invalid input (a bad vehicle file, speed, disturbance or
engine), 1 when the plugin cannot be built (no C compiler: the message says so).
"""

from __future__ import annotations

import argparse

from ._cli_arguments import disturbed_state, finite_number, output_folder
from ._cli_batch import EXIT_OK
from ._json_output import json_text
from ._problems import InvalidInputError
from ._vehicle_file import load_vehicle


def add_export_parser(commands, disturbance_help: str) -> argparse.ArgumentParser:
    """Add the ``export`` subcommand to ``commands`` (an ``add_subparsers()`` object)."""
    export = commands.add_parser(
        "export", help="write a vehicle as a model that runs on its own (MuJoCo MJCF + tyre plugin)"
    )
    export.add_argument("file", metavar="VEHICLE", help="vehicle file (TOML)")
    export.add_argument("--engine", default="mujoco", help="engine whose model is written (mujoco)")
    export.add_argument("--speed", type=float, required=True, help="forward speed [m/s], kept by the plugin")
    export.add_argument("--disturbance", action="append", metavar="STATE=VALUE", help=disturbance_help)
    export.add_argument("--out", required=True, metavar="DIR", help="folder to write the model into")
    export.add_argument("--json", action="store_true", help="print the written paths as JSON")
    export.set_defaults(run=run_export)
    return export


def run_export(args: argparse.Namespace) -> int:
    from combistab.engines import EXPORTERS, export_model
    from combistab.engines._engine import state_names

    if args.engine not in EXPORTERS:
        raise InvalidInputError(
            f"--engine {args.engine}: cannot be exported; exportable engines: {sorted(EXPORTERS)}"
        )
    speed = finite_number("--speed", args.speed, unit="m/s", above=0.0)
    out = output_folder("--out", args.out)
    vehicle = load_vehicle(args.file)
    initial = disturbed_state(args.disturbance, state_names(len(vehicle.units)))
    exported = export_model(args.engine, vehicle, speed, initial, out)
    if args.json:
        print(
            json_text({"vehicle": vehicle.name, "xml": str(exported.xml), "library": str(exported.library)})
        )
        return EXIT_OK
    print(f"{vehicle.name} at {speed:g} m/s for MuJoCo:")
    print(f"  wrote {exported.xml} (keyframe 0: the initial state)")
    print(f"  wrote {exported.library} (the combistab.tyres plugin)")
    print("  run it with plain MuJoCo:")
    print("    import mujoco")
    print(f'    mujoco.mj_loadPluginLibrary("{exported.library}")')
    print(f'    model = mujoco.MjModel.from_xml_path("{exported.xml}")')
    print("    data = mujoco.MjData(model); mujoco.mj_resetDataKeyframe(model, data, 0)")
    print("    mujoco.mj_step(model, data)  # 0.01 s per step")
    return EXIT_OK
