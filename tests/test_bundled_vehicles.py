"""The bundled vehicle files are the ones the contract and the issues specify."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import independent_model as im
import numpy as np
import pytest
from combistab.scenarios import (
    DEFAULT_VEHICLE,
    SineAtanStiffness,
    bundled_vehicle,
    bundled_vehicles,
    load_vehicle,
    lumped_wheels,
    static_loads,
)

FORMAT_DOC = Path(__file__).resolve().parents[2] / "shared" / "vehicle-format.md"


def test_bundled_files_are_listed_and_valid():
    assert sorted(bundled_vehicles()) == ["a_double", "a_triple", "nordic_a_double", "tractor_semitrailer"]
    assert DEFAULT_VEHICLE == "tractor_semitrailer"
    for path in bundled_vehicles().values():
        load_vehicle(path)
    with pytest.raises(
        ValueError,
        match=r"Invalid bundled vehicle 'x'\. Valid names: \['a_double', 'a_triple', 'nordic_a_double', "
        r"'tractor_semitrailer'\]",
    ):
        bundled_vehicle("x")


@pytest.mark.skipif(not FORMAT_DOC.exists(), reason="shared/vehicle-format.md is not beside this checkout")
def test_default_vehicle_is_exactly_the_format_example():
    example = re.search(r"```toml\n(.*?)```", FORMAT_DOC.read_text(), re.S).group(1)
    assert bundled_vehicle().read_text() == example


def test_default_vehicle_is_the_paper_fig4_loading():
    v = load_vehicle(bundled_vehicle())
    tractor, trailer = v.units
    # d1: the semitrailer's mass centre ahead of its axle (paper's Fig. 4 case: 1.104 m).
    assert trailer.cm_x_m - trailer.axles[0].x_m == pytest.approx(1.104, abs=1e-12)
    assert (tractor.mass_kg, trailer.mass_kg) == (7600.0, 25400.0)
    assert trailer.front_hitch_carries_load is True and tractor.rear_hitch_x_m == -2.095


def test_a_double_is_the_ghandriz_vehicle_with_moved_payloads():
    v = load_vehicle(bundled_vehicle("a_double"))
    assert [u.name for u in v.units] == ["tractor", "semitrailer1", "dolly", "semitrailer2"]
    assert [u.mass_kg for u in v.units] == [10250.0, 22000.0, 3700.0, 24300.0]
    assert [u.yaw_inertia_kg_m2 for u in v.units] == [46711.6, 162906.9, 7080.2, 308954.7]
    assert [u.front_hitch_carries_load for u in v.units] == [None, True, False, True]
    assert [[a.tyres for a in u.axles] for u in v.units] == [[2, 8], [6], [2, 2], [6]]
    semi1, semi2 = v.units[1], v.units[3]
    # d1 = 0.2 m and d2 = 2.0 m: mass centres ahead of their axles, as the description says.
    assert semi1.cm_x_m - semi1.axles[0].x_m == pytest.approx(0.2, abs=1e-12)
    assert semi2.cm_x_m - semi2.axles[0].x_m == pytest.approx(2.0, abs=1e-12)
    # Wet road: mu0 = 0.5 (0.9 on the dry default).
    assert (v.tyre.friction.mu0, v.tyre.friction.mu1_per_N) == (0.5, 4.0e-6)
    assert v.tyre.cornering_stiffness == SineAtanStiffness(a3_N_per_rad=171887.0, a4_N=50000.0)


# OpenPBS's "A-double with 6x4 tractor" (github.com/performance-based-standards/OpenPBS, commit
# 86c5fe9, OpenPBS/VehicleParameters/Vehicles/Adouble6x4.mo), unit by unit as published: axle
# positions L, mass centre X, front and rear coupling A, B (m, positive forward from the unit's
# first axle), axle groups, mass m [kg], yaw inertia I [kg m^2]. The A-triple repeats units 2, 3.
OPENPBS_A_DOUBLE = {
    "tractor": {
        "L": (0.0, -3.0, -4.37),
        "groups": (1, 2, 2),
        "X": -1.3647,
        "A": 0.0,
        "B": -3.4,
        "m": 9841.0,
        "I": 1e5 * 0.2991,
    },
    "semitrailer": {
        "L": (0.0, -1.3, -2.6),
        "groups": (1, 1, 1),
        "X": 2.0656,
        "A": 6.4,
        "B": -4.0,
        "m": 33101.0,
        "I": 1e5 * 5.7348,
    },
    "dolly": {
        "L": (0.0, -1.3),
        "groups": (1, 2),
        "X": 0.0609,
        "A": 3.9,
        "B": -0.65,
        "m": 3200.0,
        "I": 1e5 * 0.0728,
    },
    "last semitrailer": {
        "L": (0.0, -1.3, -2.6),
        "groups": (1, 1, 1),
        "X": 1.7499,
        "A": 6.4,
        "B": None,
        "m": 33800.0,
        "I": 1e5 * 5.5145,
    },
}
A_TRIPLE_UNITS = ("tractor", "semitrailer", "dolly", "semitrailer", "dolly", "last semitrailer")
A_TRIPLE_D3_M = 1.25
"""The file's loading of the last semitrailer: mass centre ahead of its tridem centre (its
description; OpenPBS's is 3.0499 m)."""


def contract_unit(unit: dict, *, towing: bool) -> dict:
    """An OpenPBS unit in the contract's frame: origin at the mass centre (towing unit) or the
    front coupling, each axle group lumped at the mean of its axles (OpenPBS loads a group's
    axles equally, so the lumped axle carries the group's load at that point)."""
    origin = unit["X"] if towing else unit["A"]
    groups = sorted(set(unit["groups"]))
    positions = list(zip(unit["L"], unit["groups"], strict=True))
    axles = [np.mean([x for x, g in positions if g == group]) for group in groups]
    return {
        "axles_x_m": [x - origin for x in axles],
        "cm_x_m": unit["X"] - origin,
        "rear_hitch_x_m": None if unit["B"] is None else unit["B"] - origin,
    }


def test_a_triple_is_built_from_the_openpbs_a_double_units():
    v = load_vehicle(bundled_vehicle("a_triple"))
    assert [u.name for u in v.units] == [
        "prime_mover",
        "semitrailer1",
        "dolly1",
        "semitrailer2",
        "dolly2",
        "semitrailer3",
    ]
    assert [u.front_hitch_carries_load for u in v.units] == [None, True, False, True, False, True]
    for i, (unit, kind) in enumerate(zip(v.units, A_TRIPLE_UNITS, strict=True)):
        published = OPENPBS_A_DOUBLE[kind]
        expected = contract_unit(published, towing=i == 0)
        assert unit.mass_kg == published["m"]
        # 1e-15: the file writes 1e5 * I as a decimal; the product here rounds in its last bit.
        assert unit.yaw_inertia_kg_m2 == pytest.approx(published["I"], rel=1e-15)
        # 1e-12 m: the file gives the published 4-decimal lengths' differences exactly; the
        # conversion here rounds only in the last bits (~1e-15 m).
        assert [a.x_m for a in unit.axles] == pytest.approx(expected["axles_x_m"], abs=1e-12)
        if expected["rear_hitch_x_m"] is None:
            assert unit.rear_hitch_x_m is None
        else:
            assert unit.rear_hitch_x_m == pytest.approx(expected["rear_hitch_x_m"], abs=1e-12)
        if kind != "last semitrailer":
            assert unit.cm_x_m == pytest.approx(expected["cm_x_m"], abs=1e-12)
        assert {a.track_m for a in unit.axles} == {2.5}
    # The one departure from the published loading: the last semitrailer's payload moved back.
    last = v.units[-1]
    assert last.cm_x_m - last.axles[0].x_m == pytest.approx(A_TRIPLE_D3_M, abs=1e-12)
    # OpenPBS's tyres: C = Cc Fz per axle with Cc = 5.5 /rad, i.e. linear in the load.
    law = v.tyre.cornering_stiffness
    assert (law.c1_per_rad, law.c2_per_N_rad) == (5.5, 0.0)


def test_a_triple_static_loads_match_the_independent_computation():
    path = bundled_vehicle("a_triple")
    loads = static_loads(load_vehicle(path))
    with open(path, "rb") as file:
        units = tomllib.load(file)["units"]
    expected = im.axle_loads(units)
    for unit_loads, reference in zip(loads.units, expected, strict=True):
        # 1e-12: the same lever rule solved by two implementations in another order of
        # operations (rounding ~1e-16 per operation, a few dozen operations down the chain).
        assert unit_loads.axle_loads_N == pytest.approx(reference, rel=1e-12)
    weight = im.GRAVITY * sum(unit["mass_kg"] for unit in units)
    # 1e-12: as above; every unit's weight ends on some axle (the hitch loads pass it forward).
    assert sum(sum(u.axle_loads_N) for u in loads.units) == pytest.approx(weight, rel=1e-12)
    # The kingpins carry what each semitrailer's own axle does not; the drawbars carry nothing.
    for i in (1, 3, 5):
        semitrailer = units[i]
        kingpin = im.GRAVITY * semitrailer["mass_kg"] - expected[i][0]
        if i + 1 < len(units):
            assert loads.units[i].rear_hitch_load_N == 0.0
        assert loads.units[i].front_hitch_load_N == pytest.approx(kingpin, rel=1e-12)
    assert [loads.units[i].front_hitch_load_N for i in (2, 4)] == [0.0, 0.0]


def test_a_triple_bundled_loading_is_unstable_at_road_speeds():
    # Why the file moves the last payload rearward: at the published loading the independent
    # model's V_c is 54.8 m/s, far above any road train's speed; at d3 = 1.25 m it is 26.5 m/s.
    units = im.read_units(bundled_vehicle("a_triple"))
    speed = im.critical_speed(units, list(np.arange(5.0, 65.0, 5.0)))
    # 20 to 30 m/s (72 to 108 km/h): the speeds a road train is driven at on a highway.
    assert 20.0 < speed < 30.0


def test_the_pbs_a_double_is_openpbs_adouble6x4():
    # performance-based-standards/OpenPBS, OpenPBS/Parameters/Variants/Adouble6x4.mo: masses,
    # I = 1e5 * {0.2991, 5.7348, 0.0728, 5.5145}, positions from each unit's first axle (L, X, A, B)
    v = load_vehicle(bundled_vehicle("nordic_a_double"))
    assert [u.mass_kg for u in v.units] == [9841.0, 33101.0, 3200.0, 33800.0]
    assert [u.yaw_inertia_kg_m2 for u in v.units] == pytest.approx([29910.0, 573480.0, 7280.0, 551450.0])
    tractor, semi1, dolly, semi2 = v.units
    first = tractor.axles[0].x_m
    # X = -1.3647 (mass centre behind the first axle), L = 0, -3.0, -4.37, B = -3.4
    assert [a.x_m - first for a in tractor.axles] == pytest.approx([0.0, -3.0, -4.37], abs=1e-12)
    assert tractor.rear_hitch_x_m - first == pytest.approx(-3.4, abs=1e-12) and first == 1.3647
    for unit, (x_cg, a_front, b_rear) in zip(
        (semi1, dolly, semi2), ((2.0656, 6.4, -4.0), (0.0609, 3.9, -0.65), (1.7499, 6.4, None)), strict=True
    ):
        axle1 = unit.axles[0].x_m  # the unit's first axle, a_front behind its front coupling
        assert axle1 == pytest.approx(-a_front, abs=1e-12)
        assert unit.cm_x_m - axle1 == pytest.approx(x_cg, abs=1e-12)
        if b_rear is not None:
            assert unit.rear_hitch_x_m - axle1 == pytest.approx(b_rear, abs=1e-12)
    assert v.steered_axles == (0,)
    # C = 5.5 Fz per axle (OpenPBS's cornering coefficient Cc)
    for wheel in lumped_wheels(v):
        assert wheel.cornering_stiffness_N_per_rad == pytest.approx(5.5 * wheel.load_N, rel=1e-12)
