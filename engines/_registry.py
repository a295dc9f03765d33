"""The engines by name: ``ENGINES`` and :func:`make_engine`.

Entries name the module and class, so that an engine's library (Exudyn, MuJoCo) is imported only
when that engine is built.
"""

from __future__ import annotations

import importlib

from ._engine import Engine

ENGINES: dict[str, str] = {
    "native": "combistab.engines._native:NativeEngine",
    "truncated": "combistab.engines._native:TruncatedEngine",
    "truncated5": "combistab.engines._native:Truncated5Engine",
    "exudyn": "combistab.engines._exudyn:ExudynEngine",
    "mujoco": "combistab.engines._mujoco:MujocoEngine",
}
"""Engine name -> ``"module:Class"`` of its :class:`~._engine.Engine` subclass."""

CROSS_CHECK_ENGINES = ("native", "exudyn", "mujoco")
"""The independent full nonlinear engines (``truncated`` is the truncated form of ``native``)."""


def engine_class(name: str) -> type[Engine]:
    """The engine class registered as ``name``; unknown names list the valid ones."""
    try:
        module_name, class_name = ENGINES[name].split(":")
    except KeyError:
        raise ValueError(f"Invalid engine {name!r}. Valid names: {sorted(ENGINES)}") from None
    return getattr(importlib.import_module(module_name), class_name)


def make_engine(name: str | type[Engine], vehicle, **options) -> Engine:
    """An engine by registry name (or class) for ``vehicle``; unknown names list the valid ones."""
    if isinstance(name, type) and issubclass(name, Engine):
        return name(vehicle, **options)
    return engine_class(name)(vehicle, **options)
