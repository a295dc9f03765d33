"""Static loads against hand calculations (lever rule, force and moment balance by hand)."""

from __future__ import annotations

import math

import pytest
from combistab.scenarios import (
    STANDARD_GRAVITY_M_PER_S2 as G,
)
from combistab.scenarios import (
    InputFileError,
    bundled_vehicle,
    load_vehicle,
    lumped_wheels,
    static_loads,
    vehicle_from_mapping,
)

TYRE = {
    "model": "schallamach-turner",
    "cornering_stiffness": {"law": "sine-atan", "a3_N_per_rad": 171887.0, "a4_N": 50000.0},
    "friction": {"mu0": 0.9, "mu1_per_N": 4.0e-6},
}


def axle(x, tyres=4, **extra):
    return {"x_m": x, "track_m": 2.4, "tyres": tyres, **extra}


def unit(name, mass, cm, axles, *, rear=None, carries=None):
    table = {"name": name, "mass_kg": mass, "yaw_inertia_kg_m2": 1e5, "cm_x_m": cm, "axles": axles}
    if rear is not None:
        table["rear_hitch_x_m"] = rear
    if carries is not None:
        table["front_hitch_carries_load"] = carries
    return table


def vehicle(*units):
    return vehicle_from_mapping({"name": "hand", "tyre": TYRE, "units": list(units)}, source="hand.toml")


def assert_every_unit_balances(v, loads):
    """Independent check: vertical force and pitch moment residuals of every unit vanish."""
    for i, (u, ul) in enumerate(zip(v.units, loads.units, strict=True)):
        supports = list(zip([a.x_m for a in u.axles], ul.axle_loads_N, strict=True))
        if u.front_hitch_carries_load:
            supports.append((0.0, ul.front_hitch_load_N))
        weight = u.mass_kg * G
        rear_x = u.rear_hitch_x_m or 0.0
        force = sum(q for _, q in supports) - weight - ul.rear_hitch_load_N
        moment = sum(q * x for x, q in supports) - weight * u.cm_x_m - ul.rear_hitch_load_N * rear_x
        scale = weight + ul.rear_hitch_load_N
        # 1e-12: balance is solved in closed form, so residuals are rounding only (~1e-16 per
        # operation); moments are forces times lever arms of up to 10 m, hence the 10 m scale.
        assert abs(force) <= 1e-12 * scale, f"unit {i} force residual {force}"
        assert abs(moment) <= 1e-12 * scale * 10.0, f"unit {i} moment residual {moment}"
        if i + 1 < len(v.units):
            following = loads.units[i + 1].front_hitch_load_N
            assert ul.rear_hitch_load_N == (following if v.units[i + 1].front_hitch_carries_load else 0.0)


# rel=1e-12 below: the hand formulas and the solver evaluate the same lever rule in a different
# order of operations, so they agree to rounding (~1e-16); 1e-12 leaves ample margin.


def test_default_vehicle_three_axle_loads_by_hand():
    v = load_vehicle(bundled_vehicle())
    loads = static_loads(v)
    w_trailer = 25400.0 * G
    w_tractor = 7600.0 * G
    # Semitrailer: moments about the kingpin, axle at -7.7 m, mass centre at -6.596 m.
    trailer_axle = w_trailer * 6.596 / 7.7
    kingpin = w_trailer - trailer_axle
    # Tractor: lever rule between x = 1.105 and x = -2.395 (wheelbase 3.5 m), loads at the
    # mass centre (x = 0) and the kingpin (x = -2.095).
    front = (w_tractor * 2.395 + kingpin * (2.395 - 2.095)) / 3.5
    rear = w_tractor + kingpin - front
    assert loads.units[1].axle_loads_N == pytest.approx((trailer_axle,), rel=1e-12)
    assert loads.units[1].front_hitch_load_N == pytest.approx(kingpin, rel=1e-12)
    assert loads.units[0].axle_loads_N == pytest.approx((front, rear), rel=1e-12)
    assert loads.units[0].front_hitch_load_N is None
    total = (7600.0 + 25400.0) * G
    assert abs(loads.total_axle_load_N - total) <= 1e-9 * total
    assert_every_unit_balances(v, loads)


def test_wheel_tyre_parameters_by_hand():
    v = load_vehicle(bundled_vehicle())
    rear_axle_load = static_loads(v).units[0].axle_loads_N[1]
    wheels = [w for w in lumped_wheels(v) if (w.unit_index, w.axle_index) == (0, 1)]
    assert [w.side for w in wheels] == [1, -1]
    assert [w.y_m for w in wheels] == [1.3, -1.3]
    q = rear_axle_load / 2  # two wheels
    fz = q / 2  # tyres = 4: two tyres per wheel
    c = 171887.0 * math.sin(2 * math.atan(fz / 50000.0))
    mu = 0.9 - 4.0e-6 * fz
    for w in wheels:
        assert (w.tyres, w.x_m) == (2, -2.395)
        assert w.load_N == pytest.approx(q, rel=1e-12)
        assert w.tyre_load_N == pytest.approx(fz, rel=1e-12)
        assert w.cornering_stiffness_N_per_rad == pytest.approx(2 * c, rel=1e-12)
        assert w.mu == pytest.approx(mu, rel=1e-12)
        assert w.K == pytest.approx(math.pi * 2 * c / (4 * mu * q), rel=1e-12)


def _with_single_axle_dolly(dolly_cm):
    return vehicle(
        unit("tractor", 8000.0, 0.0, [axle(1.2, 2), axle(-2.5, 8)], rear=-2.2),
        unit("semi1", 20000.0, -6.0, [axle(-7.7, 8)], rear=-10.4, carries=True),
        unit("dolly", 2500.0, dolly_cm, [axle(-3.8, 8)], rear=-3.8, carries=False),
        unit("semi2", 24000.0, -5.9, [axle(-7.9, 8)], carries=True),
    )


def test_single_axle_dolly_on_a_drawbar():
    v = _with_single_axle_dolly(-3.8)
    loads = static_loads(v)
    w2 = 24000.0 * G
    semi2_axle = w2 * 5.9 / 7.9
    fifth_wheel = w2 - semi2_axle
    assert loads.units[3].front_hitch_load_N == pytest.approx(fifth_wheel, rel=1e-12)
    # The dolly carries its own weight and the fifth-wheel load on its one axle.
    assert loads.units[2].axle_loads_N == pytest.approx((2500.0 * G + fifth_wheel,), rel=1e-12)
    # A drawbar carries no vertical load: semi1 is loaded as if it towed nothing.
    assert loads.units[2].front_hitch_load_N == 0.0
    assert loads.units[1].rear_hitch_load_N == 0.0
    assert loads.units[1].axle_loads_N == pytest.approx((20000.0 * G * 6.0 / 7.7,), rel=1e-12)
    assert_every_unit_balances(v, loads)


def test_single_axle_dolly_balance_limit_is_one_millimetre():
    fifth_wheel = 24000.0 * G * (1 - 5.9 / 7.9)
    dolly_weight = 2500.0 * G
    # Moving the dolly's mass centre by d moves the resultant by d * W / (W + fifth-wheel load).
    shift_per_cm = dolly_weight / (dolly_weight + fifth_wheel)
    static_loads(_with_single_axle_dolly(-3.8 + 0.9e-3 / shift_per_cm))  # 0.9 mm: accepted
    with pytest.raises(
        InputFileError, match=r"units\[2\]\.axles\[0\]\.x_m: -3\.8: units\[2\] rests on this one axle"
    ):
        _with_single_axle_dolly(-3.8 + 1.1e-3 / shift_per_cm)  # 1.1 mm: rejected


def test_two_axle_dolly_of_the_a_double():
    v = load_vehicle(bundled_vehicle("a_double"))
    loads = static_loads(v)
    w_semi2 = 24300.0 * G
    semi2_axle = w_semi2 * 5.9 / 7.9
    fifth_wheel = w_semi2 - semi2_axle
    w_dolly = 3700.0 * G
    # Dolly: lever rule between axles at -3.35 and -5.35 (2 m apart), weight at -3.8999, the
    # fifth-wheel load at -4.3.
    rear = (w_dolly * (3.8999 - 3.35) + fifth_wheel * (4.3 - 3.35)) / 2.0
    front = w_dolly + fifth_wheel - rear
    assert loads.units[2].axle_loads_N == pytest.approx((front, rear), rel=1e-12)
    assert loads.units[2].front_hitch_load_N == 0.0
    total = v.mass_kg * G
    assert abs(loads.total_axle_load_N - total) <= 1e-9 * total
    assert_every_unit_balances(v, loads)


def test_indeterminate_tridem_with_given_loads():
    w = 30000.0 * G
    # Tridem at -7, -8, -9 m (centroid -8 m) with equal loads; mass centre at -6 m: moments about
    # the kingpin give an axle-group load of W * 6 / 8 = 0.75 W, so 0.25 W per axle and 0.25 W
    # on the kingpin.
    given = [axle(x, 4, static_load_N=0.25 * w) for x in (-7.0, -8.0, -9.0)]
    v = vehicle(
        unit("tractor", 8000.0, 0.0, [axle(1.2, 2), axle(-2.5, 8)], rear=-2.2),
        unit("semi", 30000.0, -6.0, given, carries=True),
    )
    loads = static_loads(v)
    assert loads.units[1].axle_loads_N == pytest.approx((0.25 * w,) * 3, rel=1e-12)
    assert loads.units[1].front_hitch_load_N == pytest.approx(0.25 * w, rel=1e-12)
    assert_every_unit_balances(v, loads)


def test_indeterminate_balance_limit_is_one_per_mille():
    w = 30000.0 * G

    def with_last_axle_load(factor):
        loads = [0.25 * w, 0.25 * w, 0.25 * w * factor]
        return vehicle(
            unit("tractor", 8000.0, 0.0, [axle(1.2, 2), axle(-2.5, 8)], rear=-2.2),
            unit(
                "semi",
                30000.0,
                -6.0,
                [axle(x, 4, static_load_N=q) for x, q in zip((-7.0, -8.0, -9.0), loads, strict=True)],
                carries=True,
            ),
        )

    # Extra load e on the axle at -9 m leaves a moment residual 9 e against a limit of
    # 1e-3 * W * 9 m (span 0 .. -9 m) once the kingpin takes -e: e = 0.25 W (f - 1) <= 1e-3 W
    # means f <= 1.004.
    with_last_axle_load(1.0039)
    with pytest.raises(
        InputFileError, match=r"do not balance units\[1\] within 0\.1 %: pitch moment residual"
    ):
        with_last_axle_load(1.0041)
