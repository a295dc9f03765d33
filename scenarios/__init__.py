"""Vehicle files, their validation and static loads; later, scenario batches; and the CLI.

The vehicle-file format is a public contract: ``shared/vehicle-format.md``.

The batch-level names (verdicts, what reports read of stored runs) import the engines, which
import this package's vehicle layer: they are loaded on first use (:func:`__getattr__`).
"""

import importlib as _importlib

from ._bundled import DEFAULT_VEHICLE as DEFAULT_VEHICLE
from ._bundled import bundled_vehicle as bundled_vehicle
from ._bundled import bundled_vehicles as bundled_vehicles
from ._json_output import write_atomic as write_atomic
from ._problems import InputFileError as InputFileError
from ._problems import InvalidInputError as InvalidInputError
from ._problems import Problem as Problem
from ._static_loads import STANDARD_GRAVITY_M_PER_S2 as STANDARD_GRAVITY_M_PER_S2
from ._static_loads import StaticLoads as StaticLoads
from ._static_loads import UnitLoads as UnitLoads
from ._static_loads import static_loads as static_loads
from ._steer_input import SteerInput as SteerInput
from ._sweep_labels import SweepLabel as SweepLabel
from ._sweep_labels import loading_path_segment as loading_path_segment
from ._sweep_labels import loading_text as loading_text
from ._sweep_labels import run_speed_mps as run_speed_mps
from ._sweep_labels import speed_text as speed_text
from ._tyre_laws import STIFFNESS_LAWS as STIFFNESS_LAWS
from ._tyre_laws import ConstantStiffness as ConstantStiffness
from ._tyre_laws import LinearFriction as LinearFriction
from ._tyre_laws import QuadraticStiffness as QuadraticStiffness
from ._tyre_laws import SineAtanStiffness as SineAtanStiffness
from ._vehicle import Axle as Axle
from ._vehicle import TyreSpec as TyreSpec
from ._vehicle import Unit as Unit
from ._vehicle import Vehicle as Vehicle
from ._vehicle_chain import chain_vehicle as chain_vehicle
from ._vehicle_chain import chain_vehicle_text as chain_vehicle_text
from ._vehicle_file import load_vehicle as load_vehicle
from ._vehicle_file import load_vehicle_text as load_vehicle_text
from ._vehicle_file import vehicle_from_mapping as vehicle_from_mapping
from ._wheels import Wheel as Wheel
from ._wheels import lumped_wheels as lumped_wheels

_LAZY = {
    "COMPARISON_OFFSETS_MPS": ("._run_execution", "COMPARISON_OFFSETS_MPS"),
    "Verdict": ("._verdicts", "Verdict"),
    "batch_verdicts": ("._batch_verdicts", "batch_verdicts"),
    "folder_verdicts": ("._batch_verdicts", "folder_verdicts"),
    "relative": ("._verdicts", "relative"),
    "verdict_cells": ("._verdicts", "verdict_cells"),
    "verdict_summary": ("._verdicts", "summary"),
    "write_verdicts": ("._verdicts", "write_verdicts"),
}
"""Public name -> (module, name) of the batch layer, imported on first use."""


def __getattr__(name: str):
    if name in _LAZY:
        module, attribute = _LAZY[name]
        return getattr(_importlib.import_module(module, __name__), attribute)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
