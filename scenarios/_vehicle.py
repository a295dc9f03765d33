"""The vehicle: a chain of rigid units in the road plane, as described by a vehicle file.

Plain frozen containers. Build them with :func:`~combistab.scenarios.load_vehicle` (from a file)
or :func:`~combistab.scenarios.vehicle_from_mapping` (from parsed TOML), which enforce every rule of
the vehicle-file contract (``shared/vehicle-format.md``); constructing them directly skips it.

Geometry: each unit has its own x axis along its centreline (forward positive) and y axis to the
left. Unit 0's origin is its mass centre; a coupled unit's origin is its front hitch point, pinned
to the previous unit at that unit's ``rear_hitch_x_m``. Lengths in m, masses in kg.
"""

from __future__ import annotations

from dataclasses import dataclass

from ._tyre_laws import CorneringStiffnessLaw, LinearFriction


@dataclass(frozen=True)
class TyreSpec:
    """A tyre: the lateral-force model's registry name and its per-tyre parameter laws."""

    model: str
    cornering_stiffness: CorneringStiffnessLaw
    friction: LinearFriction


@dataclass(frozen=True)
class Axle:
    """One axle: two lumped wheels at y = +-track_m/2, each of ``tyres // 2`` tyres.

    ``static_load_N`` (the axle's total load) is given only on units with three or more
    supports; ``tyre`` overrides the vehicle's default tyre for this axle (None: the default).
    ``steered``: the file's ``steered = true`` (towing unit only); see :attr:`Vehicle.steered_axles`.
    """

    x_m: float
    track_m: float
    tyres: int
    static_load_N: float | None = None
    tyre: TyreSpec | None = None
    steered: bool = False

    @property
    def tyres_per_wheel(self) -> int:
        """Tyres lumped into each of the axle's two wheels."""
        return self.tyres // 2


@dataclass(frozen=True)
class Unit:
    """One rigid unit of the chain.

    ``front_hitch_carries_load`` is None for the towing unit (it has no front hitch), True for a
    kingpin on a fifth wheel, False for a drawbar. ``rear_hitch_x_m`` is None on the last unit.
    """

    name: str
    mass_kg: float
    yaw_inertia_kg_m2: float
    cm_x_m: float
    axles: tuple[Axle, ...]
    rear_hitch_x_m: float | None = None
    front_hitch_carries_load: bool | None = None

    @property
    def is_towing(self) -> bool:
        """Whether this is unit 0 (no front hitch)."""
        return self.front_hitch_carries_load is None


@dataclass(frozen=True)
class Vehicle:
    """A combination vehicle: the default tyre and the units, towing unit first.

    ``source`` names where it came from (the file path), for messages.
    """

    name: str
    tyre: TyreSpec
    units: tuple[Unit, ...]
    description: str | None = None
    source: str = "<vehicle>"

    def axle_tyre(self, unit_index: int, axle_index: int) -> TyreSpec:
        """The tyre fitted to an axle: its own override, else the vehicle's default."""
        return self.units[unit_index].axles[axle_index].tyre or self.tyre

    @property
    def steered_axles(self) -> tuple[int, ...]:
        """Indices of the towing unit's axles that the steer angle delta(t) turns: those marked
        ``steered``, else the first axle (the contract's default)."""
        marked = tuple(k for k, axle in enumerate(self.units[0].axles) if axle.steered)
        return marked or (0,)

    @property
    def mass_kg(self) -> float:
        """Total mass of the combination [kg]."""
        return sum(unit.mass_kg for unit in self.units)
