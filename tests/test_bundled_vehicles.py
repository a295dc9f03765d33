"""The bundled vehicle files are the ones the contract and the issues specify."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from combistab.scenarios import (
    DEFAULT_VEHICLE,
    SineAtanStiffness,
    bundled_vehicle,
    bundled_vehicles,
    load_vehicle,
)

FORMAT_DOC = Path(__file__).resolve().parents[2] / "shared" / "vehicle-format.md"


def test_bundled_files_are_listed_and_valid():
    assert sorted(bundled_vehicles()) == ["a_double", "tractor_semitrailer"]
    assert DEFAULT_VEHICLE == "tractor_semitrailer"
    for path in bundled_vehicles().values():
        load_vehicle(path)
    with pytest.raises(
        ValueError, match=r"Invalid bundled vehicle 'x'\. Valid names: \['a_double', 'tractor_semitrailer'\]"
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
