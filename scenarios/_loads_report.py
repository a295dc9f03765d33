"""The static-load report of a vehicle: the JSON document and the text table of ``combistab loads``.

The JSON shape is a contract scripts rely on::

    {"vehicle": NAME, "gravity_m_per_s2": g, "total_weight_N": W,
     "units": [{"name": ..., "front_hitch_load_N": ..., "rear_hitch_load_N": ...,
                "axles": [{"x_m": ..., "tyres": ..., "axle_load_N": ..., "wheel_load_N": ...,
                           "tyre_load_N": ..., "tyre_cornering_stiffness_N_per_rad": ...,
                           "wheel_cornering_stiffness_N_per_rad": ..., "mu": ..., "K": ...}]}]}

``front_hitch_load_N`` is null for the towing unit and 0 for a drawbar. Values per axle are those
of either of its two (identical) lumped wheels, except ``axle_load_N``.
"""

from __future__ import annotations

from typing import Any

from ._static_loads import static_loads
from ._vehicle import Vehicle
from ._wheels import LEFT, lumped_wheels


def loads_document(vehicle: Vehicle) -> dict[str, Any]:
    """The JSON-ready static-load report (see the module docstring for its shape)."""
    loads = static_loads(vehicle)
    wheels = {(w.unit_index, w.axle_index): w for w in lumped_wheels(vehicle, loads) if w.side == LEFT}
    units = []
    for i, (unit, unit_loads) in enumerate(zip(vehicle.units, loads.units, strict=True)):
        axles = []
        for j, (axle, axle_load) in enumerate(zip(unit.axles, unit_loads.axle_loads_N, strict=True)):
            wheel = wheels[i, j]
            axles.append(
                {
                    "x_m": axle.x_m,
                    "tyres": axle.tyres,
                    "axle_load_N": axle_load,
                    "wheel_load_N": wheel.load_N,
                    "tyre_load_N": wheel.tyre_load_N,
                    "tyre_cornering_stiffness_N_per_rad": wheel.tyre_cornering_stiffness_N_per_rad,
                    "wheel_cornering_stiffness_N_per_rad": wheel.cornering_stiffness_N_per_rad,
                    "mu": wheel.mu,
                    "K": wheel.K,
                }
            )
        units.append(
            {
                "name": unit.name,
                "front_hitch_load_N": unit_loads.front_hitch_load_N,
                "rear_hitch_load_N": unit_loads.rear_hitch_load_N,
                "axles": axles,
            }
        )
    return {
        "vehicle": vehicle.name,
        "gravity_m_per_s2": loads.gravity_m_per_s2,
        "total_weight_N": vehicle.mass_kg * loads.gravity_m_per_s2,
        "units": units,
    }


def loads_table(document: dict[str, Any]) -> str:
    """The report as an aligned text table (forces in kN, stiffness in kN/rad)."""
    header = (
        f"{'unit':<14}{'hitch kN':>9}{'x m':>9}{'tyres':>6}{'axle kN':>9}{'wheel kN':>9}"
        f"{'tyre kN':>9}{'c kN/rad':>10}{'C kN/rad':>10}{'mu':>7}{'K':>7}"
    )
    lines = [
        f"{document['vehicle']}: total weight {document['total_weight_N'] / 1e3:.2f} kN "
        f"(g = {document['gravity_m_per_s2']} m/s^2); c per tyre, C per lumped wheel (tyres/2 tyres)",
        header,
        "-" * len(header),
    ]
    for unit in document["units"]:
        hitch = unit["front_hitch_load_N"]
        hitch_text = "-" if hitch is None else f"{hitch / 1e3:.2f}"
        for j, axle in enumerate(unit["axles"]):
            lines.append(
                f"{unit['name'] if j == 0 else '':<14}{hitch_text if j == 0 else '':>9}"
                f"{axle['x_m']:>9.3f}{axle['tyres']:>6d}{axle['axle_load_N'] / 1e3:>9.2f}"
                f"{axle['wheel_load_N'] / 1e3:>9.2f}{axle['tyre_load_N'] / 1e3:>9.2f}"
                f"{axle['tyre_cornering_stiffness_N_per_rad'] / 1e3:>10.2f}"
                f"{axle['wheel_cornering_stiffness_N_per_rad'] / 1e3:>10.2f}"
                f"{axle['mu']:>7.3f}{axle['K']:>7.3f}"
            )
    return "\n".join(lines)
