"""Engine models written as files that run without combistab: ``EXPORTERS`` and :func:`export_model`.

Entries name the module and function, so that the engine's library is imported only when its
model is exported (as :mod:`._registry` does for the engines).
"""

from __future__ import annotations

import importlib
from pathlib import Path

EXPORTERS: dict[str, str] = {
    "mujoco": "combistab.engines._mujoco_export:export_mujoco",
}
"""Engine name -> ``"module:function"`` writing its model (``(vehicle, speed, state, out_dir)``)."""


def export_model(engine: str, vehicle, speed_mps: float, initial_state, out_dir: str | Path):
    """Write ``engine``'s model of ``vehicle`` at ``speed_mps`` from ``initial_state`` (n_states,)
    into ``out_dir``; returns what the exporter wrote (MuJoCo: an ``ExportedModel``).

    Raises ValueError for an engine without an exporter (the message lists the ones with one).
    """
    try:
        module_name, function_name = EXPORTERS[engine].split(":")
    except KeyError:
        raise ValueError(
            f"engine {engine!r} cannot be exported; exportable engines: {sorted(EXPORTERS)}"
        ) from None
    function = getattr(importlib.import_module(module_name), function_name)
    return function(vehicle, speed_mps, initial_state, out_dir)
