"""A one-unit vehicle against the textbook linear single-track (bicycle) model.

For a two-axle rigid vehicle with axle cornering stiffnesses C_f, C_r (both wheels of an axle)
at a, -b from the mass centre, the linear lateral/yaw equations are (e.g. Mitschke & Wallentowitz,
"Dynamik der Kraftfahrzeuge", ch. on the single-track model):

    v' = -(C_f + C_r) / (m V) v - ((a C_f - b C_r) / (m V) + V) r
    r' = -(a C_f - b C_r) / (I V) v - (a^2 C_f + b^2 C_r) / (I V) r

The track width does not enter the linear part (it enters through the longitudinal wheel
velocities, at third order).
"""

from __future__ import annotations

import numpy as np
from combistab.derive import derive, parameter_values
from combistab.scenarios import vehicle_from_mapping

TRUCK = {
    "name": "rigid truck",
    "tyre": {
        "model": "schallamach-turner",
        "cornering_stiffness": {"law": "constant", "value_N_per_rad": 150000.0},
        "friction": {"mu0": 0.8, "mu1_per_N": 0.0},
    },
    "units": [
        {
            "name": "truck",
            "mass_kg": 12000.0,
            "yaw_inertia_kg_m2": 60000.0,
            "cm_x_m": 0.0,
            "axles": [
                {"x_m": 2.0, "track_m": 2.0, "tyres": 2},
                {"x_m": -3.0, "track_m": 1.8, "tyres": 4},
            ],
        }
    ],
}


def test_one_unit_linear_part_is_the_single_track_model(tmp_path):
    vehicle = vehicle_from_mapping(TRUCK, source="truck")
    derivation = derive(vehicle, order=3, cache_dir=tmp_path)
    assert derivation.states == ("v", "r")
    p = derivation.parameter_vector(parameter_values(vehicle))
    m, inertia, a, b = 12000.0, 60000.0, 2.0, 3.0
    c_front = 2 * 150000.0  # two wheels of one tyre
    c_rear = 2 * 2 * 150000.0  # two wheels of two tyres
    for speed in (5.0, 20.0, 35.0):
        expected = np.array(
            [
                [-(c_front + c_rear) / (m * speed), -(a * c_front - b * c_rear) / (m * speed) - speed],
                [
                    -(a * c_front - b * c_rear) / (inertia * speed),
                    -(a**2 * c_front + b**2 * c_rear) / (inertia * speed),
                ],
            ]
        )
        # 1e-12 relative: the same rational expressions evaluated in a different order.
        np.testing.assert_allclose(derivation.truncated.linear(speed, p), expected, rtol=1e-12)


def test_only_odd_degrees_survive(derived):
    for stem in ("tractor_semitrailer", "a_double"):
        derivation, _ = derived(stem, 3)
        a, b, c = derivation.truncated.coefficients(20.0, np.ones(len(derivation.parameters)))
        assert c.shape[1] == 0 and b.shape[1] > 0
        text = (derivation.directory / "equations.json").read_text()
        import json

        for equation in json.loads(text)["equations"]:
            assert all(sum(map(int, key.split(","))) % 2 == 1 for key in equation["terms"])
