"""The engines by name: ``ENGINES`` and :func:`make_engine`."""

from __future__ import annotations

from ._engine import Engine
from ._native import NativeEngine, TruncatedEngine

ENGINES: dict[str, type[Engine]] = {
    NativeEngine.name: NativeEngine,
    TruncatedEngine.name: TruncatedEngine,
}


def make_engine(name: str | type[Engine], vehicle, **options) -> Engine:
    """An engine by registry name (or class) for ``vehicle``; unknown names list the valid ones."""
    if isinstance(name, type) and issubclass(name, Engine):
        return name(vehicle, **options)
    try:
        engine_class = ENGINES[name]
    except KeyError:
        raise ValueError(f"Invalid engine {name!r}. Valid names: {sorted(ENGINES)}") from None
    return engine_class(vehicle, **options)
