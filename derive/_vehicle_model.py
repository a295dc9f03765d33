"""From a vehicle file to a symbolic :class:`~._model.MultibodyModel` and its parameter values.

Parameter symbols (unit i = 0 the towing unit, axle k of that unit; lengths in m, as in the file):

    m_i, I_i       mass [kg] and yaw inertia about the mass centre [kg m^2]
    c_i            mass-centre x of a coupled unit (unit 0's origin is its mass centre)
    h_i            rear-hitch x of every unit but the last
    x_i_k, w_i_k   axle x and track
    Q_i_k, C_i_k, mu_i_k   load [N], cornering stiffness [N/rad] and friction of each of the
                   axle's two lumped wheels (the same for left and right: the vehicle is
                   symmetric, and sharing the symbols lets left-right terms cancel exactly)
    V              forward speed [m/s]
    delta          steer angle [rad] of the towing unit's steered axles (``Vehicle.steered_axles``),
                   an input: 0 in :func:`parameter_values`, set per instant by a steered run; the
                   truncated equations are those of the straight-ahead vehicle (delta = 0)

Numbers enter only through :func:`parameter_values`, from the file and its static loads.
"""

from __future__ import annotations

import sympy
from combistab.scenarios import Vehicle, lumped_wheels
from combistab.scenarios._wheels import LEFT

from ._model import MultibodyModel

SPEED = sympy.Symbol("V")
"""The forward-speed parameter V [m/s]."""

STEER = sympy.Symbol("delta")
"""The steer angle delta [rad] of the steered wheels (positive: to the left)."""


def _unit_symbols(i: int) -> dict[str, sympy.Symbol]:
    return {name: sympy.Symbol(f"{name}_{i}") for name in ("m", "I", "c", "h")}


def _axle_symbols(i: int, k: int) -> dict[str, sympy.Symbol]:
    return {name: sympy.Symbol(f"{name}_{i}_{k}") for name in ("x", "w", "Q", "C", "mu")}


def vehicle_model(vehicle: Vehicle) -> MultibodyModel:
    """The symbolic model of a vehicle: one body per unit, two tyres per axle."""
    model = MultibodyModel(vehicle.name)
    steered = set(vehicle.steered_axles)
    previous = None
    for i, unit in enumerate(vehicle.units):
        s = _unit_symbols(i)
        if i == 0:
            model.add_body(unit.name, mass=s["m"], yaw_inertia=s["I"])
        else:
            model.add_body(
                unit.name,
                parent=previous.name,
                joint_x=_unit_symbols(i - 1)["h"],
                cm_x=s["c"],
                mass=s["m"],
                yaw_inertia=s["I"],
            )
        for k, axle in enumerate(unit.axles):
            a = _axle_symbols(i, k)
            for side, label in ((1, "L"), (-1, "R")):
                point = model.add_point(
                    f"{unit.name}.axle{k}.{label}", body=unit.name, x=a["x"], y=side * a["w"] / 2
                )
                model.add_tyre(
                    point.name,
                    load=a["Q"],
                    cornering_stiffness=a["C"],
                    friction=a["mu"],
                    model=(axle.tyre or vehicle.tyre).model,
                    steer=STEER if i == 0 and k in steered else 0,
                )
        previous = unit
    model.set_forward_speed(SPEED)
    return model


def parameter_values(vehicle: Vehicle) -> dict[sympy.Symbol, float]:
    """Numeric value of every parameter symbol of :func:`vehicle_model` (not V; delta = 0)."""
    values: dict[sympy.Symbol, float] = {}
    for i, unit in enumerate(vehicle.units):
        s = _unit_symbols(i)
        values[s["m"]] = unit.mass_kg
        values[s["I"]] = unit.yaw_inertia_kg_m2
        if i > 0:
            values[s["c"]] = unit.cm_x_m
        if unit.rear_hitch_x_m is not None:
            values[s["h"]] = unit.rear_hitch_x_m
        for k, axle in enumerate(unit.axles):
            a = _axle_symbols(i, k)
            values[a["x"]] = axle.x_m
            values[a["w"]] = axle.track_m
    for wheel in lumped_wheels(vehicle):
        if wheel.side != LEFT:
            continue
        a = _axle_symbols(wheel.unit_index, wheel.axle_index)
        values[a["Q"]] = wheel.load_N
        values[a["C"]] = wheel.cornering_stiffness_N_per_rad
        values[a["mu"]] = wheel.mu
    values[STEER] = 0.0  # straight ahead; last, so that code drawing one number per parameter in
    # this order (tests perturbing the vehicle) draws for the physical parameters as before
    return values
