"""Reading a vehicle file (``shared/vehicle-format.md``) into a validated :class:`Vehicle`.

Checking happens in two stages, each listing every problem it finds at once:

1. the schema: unknown, missing and wrongly typed keys; non-finite and non-physical values; the
   chain's structure (rear hitch on the last unit, a unit without axles, an indeterminate unit
   without ``static_load_N``, ...);
2. the physics that needs the numbers, on everything that parsed: static balance of the
   unbroken tail of the chain (loads flow from the last unit forward, so it stops at the last
   unit that failed stage 1; :mod:`._static_loads`) and positive tyre stiffness and friction at
   the loads of every unit that does not tip (:mod:`._wheels`).

The problems of both stages are raised together as one :class:`InputFileError`; nothing is
returned from a file that fails.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from combistab.engines._tyre import TYRE_MODELS  # the tyre plug-in registry alone (no engine)

from ._key_paths import with_value
from ._problems import MISSING, InputFileError, Problem
from ._static_loads import solve_chain
from ._table_reader import TableReader, read_toml_file, read_toml_text
from ._tyre_laws import STIFFNESS_LAWS, LinearFriction, law_keys
from ._vehicle import Axle, TyreSpec, Unit, Vehicle
from ._wheels import wheels_at_loads


def load_vehicle(path: str | Path, *, overrides: Mapping[str, float] | None = None) -> Vehicle:
    """Read and validate a vehicle file, optionally with numeric keys replaced.

    ``overrides`` maps key paths such as ``"units[3].cm_x_m"`` to values; the result is
    validated as a whole, exactly as if the file said so.

    Raises
    ------
    InputFileError
        Listing every problem as ``file: key.path: value: rule``.
    InvalidInputError
        For an override whose key path is not a numeric key of the file.
    """
    document = read_toml_file(path)
    for key, value in (overrides or {}).items():
        document = with_value(document, key, value, source=str(path))
    return vehicle_from_mapping(document, source=str(path))


def load_vehicle_text(text: str, *, source: str, overrides: Mapping[str, float] | None = None) -> Vehicle:
    """:func:`load_vehicle` on a vehicle file's ``text`` (e.g. shipped to a worker); ``source``
    (the original path) names it in every problem and in ``Vehicle.source``."""
    document = read_toml_text(text, source=source)
    for key, value in (overrides or {}).items():
        document = with_value(document, key, value, source=source)
    return vehicle_from_mapping(document, source=source)


def vehicle_from_mapping(data: Mapping[str, Any], *, source: str = "<vehicle>") -> Vehicle:
    """Validate parsed TOML (a mapping as ``tomllib`` returns it) and build the vehicle."""
    problems: list[Problem] = []
    vehicle, tyre, units = _read_vehicle(TableReader(data, "", problems), source)
    _check_balance_and_tyres(tyre, units, problems)
    if problems or vehicle is None:
        raise InputFileError(source, problems)
    return vehicle


def _check_balance_and_tyres(
    tyre: TyreSpec | None, units: list[Unit | None], problems: list[Problem]
) -> None:
    """Stage 2 on what parsed: the unbroken tail of the chain (loads flow from the last unit
    forward), and the tyres at the loads of every unit that does not tip."""
    tail: list[tuple[int, Unit]] = []
    for index in reversed(range(len(units))):
        if units[index] is None:
            break
        tail.insert(0, (index, units[index]))
    loads = solve_chain(tail, problems)
    standing = {
        i: u
        for i, u in loads.items()
        if all(q > 0 for q in u.axle_loads_N) and (u.front_hitch_load_N or 1) > 0
    }
    wheels_at_loads(tail, standing, tyre, problems)


def _read_vehicle(doc: TableReader, source: str) -> tuple[Vehicle | None, TyreSpec | None, list[Unit | None]]:
    """The vehicle (None if anything is wrong), and the default tyre and units that parsed."""
    name = doc.string("name")
    description = doc.string("description", optional=True, allow_empty=True, free_text=True)
    tyre_table = doc.table("tyre")
    tyre = _read_tyre(tyre_table) if tyre_table else None
    unit_tables = doc.tables("units")
    units: list[Unit | None] = []
    if unit_tables is not None:
        if not unit_tables:
            doc.report("units", [], "at least one unit (the towing unit) is required")
        for index, table in enumerate(unit_tables):
            units.append(_read_unit(table, index, len(unit_tables)) if table else None)
    doc.finish()
    _check_unique_names(doc, units)
    if name is None or tyre is None or unit_tables is None or not units or None in units:
        return None, tyre, units
    return (
        Vehicle(name=name, description=description, tyre=tyre, units=tuple(units), source=source),
        tyre,
        units,
    )


def _read_tyre(table: TableReader) -> TyreSpec | None:
    model = table.string("model", choices=TYRE_MODELS, what="tyre model")
    stiffness = _read_stiffness_law(table.table("cornering_stiffness"))
    friction = _read_law(table.table("friction"), LinearFriction)
    table.finish()
    if model is None or stiffness is None or friction is None:
        return None
    return TyreSpec(model=model, cornering_stiffness=stiffness, friction=friction)


def _read_stiffness_law(table: TableReader | None) -> Any:
    if table is None:
        return None
    law = table.string("law", choices=STIFFNESS_LAWS, what="cornering-stiffness law")
    if law is None:
        # Without a known law its keys are unknown too: report nothing more for this table.
        return None
    return _read_law(table, STIFFNESS_LAWS[law])


def _read_law(table: TableReader | None, law_class: type) -> Any:
    if table is None:
        return None
    values = {name: table.number(name, **bounds) for name, bounds in law_keys(law_class)}
    table.finish()
    if None in values.values():
        return None
    return law_class(**values)


def _read_unit(table: TableReader, index: int, count: int) -> Unit | None:
    towing = index == 0
    name = table.string("name")
    mass = table.number("mass_kg", above=0.0)
    inertia = table.number("yaw_inertia_kg_m2", above=0.0)
    if towing:
        cm_x = table.number("cm_x_m", equal_to=0.0, why="the towing unit's origin is its mass centre")
        table.forbid("front_hitch_carries_load", "the towing unit has no front hitch; remove the key")
        carries_load: bool | None = None
    else:
        cm_x = table.number("cm_x_m")
        carries_load = table.boolean("front_hitch_carries_load")
    if index == count - 1:
        table.forbid("rear_hitch_x_m", "the last unit tows nothing; remove the key")
        rear_hitch = None
    else:
        rear_hitch = table.number("rear_hitch_x_m", optional=True)
        if not table.has("rear_hitch_x_m"):
            table.report(
                "rear_hitch_x_m", MISSING, f"required key is missing: units[{index + 1}] is coupled here"
            )
    axle_tables = table.tables("axles")
    axles: list[Axle | None] = []
    if axle_tables is not None:
        if not axle_tables:
            table.report("axles", [], "every unit needs at least one axle")
        axles = [_read_axle(a) if a else None for a in axle_tables]
        marks = [a.raw("steered") for a in axle_tables if a and a.has("steered")]
        if towing and marks and not any(mark is True for mark in marks):
            table.report(
                "axles",
                [a.raw("steered") if a and a.has("steered") else None for a in axle_tables],
                "steered = false on every axle that says it: at least one axle must be steered "
                "(without the key on any axle, the first one is)",
            )
        if not towing:
            for a in axle_tables:
                if a and a.raw("steered") is True:
                    a.report(
                        "steered", a.raw("steered"), "only the towing unit's (units[0]) axles are steered"
                    )
    table.finish()
    loads_ok = True
    if axle_tables and (towing or carries_load is not None):
        loads_ok = _check_load_keys(table, axle_tables, support_count=len(axle_tables) + bool(carries_load))
    fields = (name, mass, inertia, cm_x, axle_tables)
    if None in fields or not axles or None in axles or (not towing and carries_load is None) or not loads_ok:
        return None
    if index != count - 1 and rear_hitch is None:
        return None
    return Unit(
        name=name,
        mass_kg=mass,
        yaw_inertia_kg_m2=inertia,
        cm_x_m=cm_x,
        axles=tuple(axles),
        rear_hitch_x_m=rear_hitch,
        front_hitch_carries_load=carries_load,
    )


def _read_axle(table: TableReader) -> Axle | None:
    x = table.number("x_m")
    track = table.number("track_m", above=0.0)
    tyres = table.integer("tyres")
    if tyres is not None and (tyres <= 0 or tyres % 2):
        table.report("tyres", tyres, "must be a positive even number (two lumped wheels of tyres/2 each)")
        tyres = None
    load = table.number("static_load_N", optional=True, above=0.0)
    steered = table.boolean("steered", optional=True)
    tyre_table = table.table("tyre", optional=True)
    tyre = _read_tyre(tyre_table) if tyre_table else None
    table.finish()
    if None in (x, track, tyres) or (tyre_table is not None and tyre is None):
        return None
    if table.has("static_load_N") and load is None:
        return None
    if table.has("steered") and steered is None:
        return None
    return Axle(x_m=x, track_m=track, tyres=tyres, static_load_N=load, tyre=tyre, steered=bool(steered))


def _check_load_keys(unit: TableReader, axles: list[TableReader | None], *, support_count: int) -> bool:
    """static_load_N on every axle of an indeterminate unit, and on no axle of a determinate one."""
    ok = True
    for axle in axles:
        if axle is None:
            continue
        given = axle.has("static_load_N")
        if (support_count >= 3) != given:
            ok = False
        if support_count >= 3 and not given:
            axle.report(
                "static_load_N",
                MISSING,
                f"required: {unit.path} has {support_count} supports, so its loads are statically "
                "indeterminate and every axle must give its load",
            )
        elif support_count < 3 and given:
            axle.report(
                "static_load_N",
                axle.raw("static_load_N"),
                f"only for a unit with three or more supports; {unit.path} has {support_count} "
                "and its loads follow from balance",
            )
    return ok


def _check_unique_names(doc: TableReader, units: list[Unit | None]) -> None:
    seen: dict[str, int] = {}
    for index, unit in enumerate(units):
        if unit is None:
            continue
        if unit.name in seen:
            doc.report(
                f"units[{index}].name",
                unit.name,
                f"unit names must be unique (units[{seen[unit.name]}] has it too)",
            )
        else:
            seen[unit.name] = index
