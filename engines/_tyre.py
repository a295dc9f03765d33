"""Tyre models: the interface every lateral-force law implements, and the registry by name.

A tyre model is a pure function of one lumped wheel's tan(slip angle), static vertical load,
cornering stiffness and friction level; it keeps no state. Every engine and ``derive/`` use the
one registered definition through a thin adapter, so there is exactly one copy of each law.

Adding a model: write one module with a frozen dataclass implementing :class:`TyreModel`, and add
one entry to :data:`TYRE_MODELS`.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

from ._schallamach_turner import SchallamachTurner


@runtime_checkable
class TyreModel(Protocol):
    """The contract of a lateral tyre-force law (all quantities for one lumped wheel).

    1. ``lateral_force(tan_slip, load_N, cornering_stiffness_N_per_rad, mu)`` returns the lateral
       force S [N] along the wheel's unit y axis. ``tan_slip`` is the lateral over the
       longitudinal velocity of the wheel point in its unit's frame; S has the opposite sign
       (the force opposes the slip). Arguments may be floats, NumPy arrays (broadcast) or SymPy
       expressions; the result is of the same kind.
    2. The law is odd in ``tan_slip`` and ``d S / d tan_slip = -cornering_stiffness`` at 0.
    3. ``series_coefficients(load_N, cornering_stiffness_N_per_rad, mu, order=n)`` returns the
       coefficients (s_1, s_3, ...) of the odd Taylor series of ``lateral_force`` in
       ``tan_slip`` through degree ``n``, exact for SymPy arguments; ``lateral_force_series``
       evaluates that polynomial.
    """

    name: str

    def lateral_force(
        self, tan_slip: Any, load_N: Any, cornering_stiffness_N_per_rad: Any, mu: Any
    ) -> Any: ...

    def series_coefficients(
        self, load_N: Any, cornering_stiffness_N_per_rad: Any, mu: Any, *, order: int
    ) -> tuple[Any, ...]: ...

    def lateral_force_series(
        self, tan_slip: Any, load_N: Any, cornering_stiffness_N_per_rad: Any, mu: Any, *, order: int
    ) -> Any: ...


TYRE_MODELS: dict[str, TyreModel] = {
    SchallamachTurner.name: SchallamachTurner(),
}


def tyre_model(name: str) -> TyreModel:
    """The registered tyre model called ``name``.

    Raises
    ------
    ValueError
        If no model has that name; the message lists the valid names.
    """
    try:
        return TYRE_MODELS[name]
    except KeyError:
        raise ValueError(f"Invalid tyre model {name!r}. Valid names: {sorted(TYRE_MODELS)}") from None
