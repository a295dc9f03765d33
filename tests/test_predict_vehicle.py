"""Vehicle predictions against independent routes: finite-difference third derivatives of the
full equations, a hand-derived linear model with its Routh-Hurwitz critical speed, and limit
cycles of the full equations found by shooting."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
import sympy
from combistab.derive import parameter_values, predict, vehicle_parameter_vector
from combistab.derive._normal_form import multilinear
from combistab.engines._shooting import periodic_orbit
from combistab.scenarios import bundled_vehicle, load_vehicle, vehicle_from_mapping


def load_vehicle_default():
    return load_vehicle(bundled_vehicle())


def test_k3_matches_finite_difference_third_derivatives(derived):
    derivation, vehicle = derived("tractor_semitrailer", 3)
    prediction = predict(vehicle, order=3, derivation=derivation)
    nf = prediction.normal_form
    p = vehicle_parameter_vector(derivation, vehicle)
    speed = prediction.critical.speed_mps

    def cubic_fd(y):
        """F3(u) = (1/6) d^3/ds^3 f(s u) at s = 0, five-point stencil + Richardson."""
        y = np.atleast_2d(y)
        out = []
        for u in y:

            def third(h, u=u):
                f = lambda s: derivation.full.rhs(s * u, speed, p)  # noqa: E731
                return (f(2 * h) - 2 * f(h) + 2 * f(-h) - f(-2 * h)) / (2 * h**3)

            h = 0.02 / max(1.0, np.max(np.abs(u)))
            out.append(((4 * third(h / 2) - third(h)) / 3) / 6)
        return np.array(out)

    c = multilinear(cubic_fd, 3, nf.q, nf.q, np.conj(nf.q))
    k3_fd = 0.5 * np.vdot(nf.p, c).real
    # 1e-5 relative: after Richardson the stencil error is O(h^4), ~1e-7 at h ~ 0.007 here; rounding
    # contributes ~1e-16 |f| / h^3 ~ 1e-10; the margin covers the polarization's cancellation.
    assert k3_fd == pytest.approx(nf.K3, rel=1e-5)
    # Calibrated (issue 16): ~10x the measured -4.4e-9 (2026-12-15).
    assert k3_fd == pytest.approx(nf.K3, rel=5e-8)


TRUCK_TRAILER = {
    "name": "truck with centre-axle trailer",
    "tyre": {
        "model": "schallamach-turner",
        "cornering_stiffness": {"law": "constant", "value_N_per_rad": 120000.0},
        "friction": {"mu0": 0.8, "mu1_per_N": 0.0},
    },
    "units": [
        {
            "name": "truck",
            "mass_kg": 9000.0,
            "yaw_inertia_kg_m2": 40000.0,
            "cm_x_m": 0.0,
            "rear_hitch_x_m": -4.5,
            "axles": [{"x_m": 1.8, "track_m": 2.0, "tyres": 2}, {"x_m": -2.6, "track_m": 1.8, "tyres": 4}],
        },
        {
            "name": "trailer",
            "front_hitch_carries_load": False,
            "mass_kg": 8000.0,
            "yaw_inertia_kg_m2": 60000.0,
            "cm_x_m": -5.0,
            "axles": [{"x_m": -5.0, "track_m": 2.0, "tyres": 4}],
        },
    ],
}


def hand_linear_model(values):
    """A(V) of the linear truck + centre-axle trailer, from linearised free-body equations.

    States (phi, v, r, dphi); linear tyres S = -C alpha per axle (C = both wheels):
    truck axle k: alpha = (v + r x_k) / V; trailer: alpha = (v + r h - V phi + (r + dphi) x_t) / V.
    Truck lateral:  m_a (v' + r V) = S_1 + S_2 - H
    Truck yaw:      I_a r' = x_1 S_1 + x_2 S_2 - h H
    Trailer lateral: m_b (v' + r V + h r' + c (r' + phi'')) = S_t + H
    Trailer yaw:    I_b (r' + phi'') = (x_t - c) S_t - c H
    with H the lateral hitch force on the trailer, eliminated with the first equation.
    """
    V, phi, v, r, dphi = sympy.symbols("V phi v r dphi")
    vd, rd, pdd = sympy.symbols("vd rd pdd")
    g = lambda name: values[sympy.Symbol(name)]  # noqa: E731
    m_a, m_b, i_a, i_b, h, c = g("m_0"), g("m_1"), g("I_0"), g("I_1"), g("h_0"), g("c_1")
    axles = [(g("x_0_0"), 2 * g("C_0_0")), (g("x_0_1"), 2 * g("C_0_1"))]
    x_t, c_t = g("x_1_0"), 2 * g("C_1_0")
    s_truck = [-ck * (v + r * xk) / V for xk, ck in axles]
    s_trailer = -c_t * (v + r * h - V * phi + (r + dphi) * x_t) / V
    hitch = sum(s_truck) - m_a * (vd + r * V)
    equations = [
        i_a * rd - (sum(xk * sk for (xk, _), sk in zip(axles, s_truck, strict=True)) - h * hitch),
        m_b * (vd + r * V + h * rd + c * (rd + pdd)) - (s_trailer + hitch),
        i_b * (rd + pdd) - ((x_t - c) * s_trailer - c * hitch),
    ]
    solution = sympy.solve(equations, [vd, rd, pdd], dict=True)[0]
    rows = [sympy.Matrix([dphi]), sympy.Matrix([solution[vd], solution[rd], solution[pdd]])]
    rhs = sympy.Matrix.vstack(*rows)
    return V, rhs.jacobian([phi, v, r, dphi])


def test_linear_truck_trailer_critical_speed_is_the_routh_hurwitz_root(tmp_path):
    vehicle = vehicle_from_mapping(TRUCK_TRAILER, source="truck-trailer")
    values = parameter_values(vehicle)
    V, a_hand = hand_linear_model(values)
    lam = sympy.Symbol("lam")
    a4, a3, a2, a1, a0 = a_hand.charpoly(lam).all_coeffs()  # monic: a4 = 1
    # Routh-Hurwitz for a quartic a4 l^4 + a3 l^3 + a2 l^2 + a1 l + a0 with a_i > 0: a complex pair
    # crosses the imaginary axis where a3 a2 a1 - a4 a1^2 - a0 a3^2 = 0.
    hurwitz = sympy.lambdify(V, a3 * a2 * a1 - a4 * a1**2 - a0 * a3**2)
    prediction = predict(vehicle, order=3, cache_dir=tmp_path)
    v_c = prediction.critical.speed_mps
    assert prediction.critical.instability == "flutter"
    from scipy.optimize import brentq

    speeds = np.linspace(1.0, 60.0, 600)
    signs = np.sign([hurwitz(s) for s in speeds])
    k = int(np.argmax(signs != signs[0]))
    routh = brentq(hurwitz, speeds[k - 1], speeds[k], xtol=1e-12)
    # 1e-8 relative: both are roots located to ~1e-10 m/s of exactly the same linear model.
    assert v_c == pytest.approx(routh, rel=1e-8)
    # And the generated A(V) is the hand-derived one (1e-10: rational expressions, reordered).
    a_num = sympy.lambdify(V, a_hand)
    from combistab.derive import derive

    derivation = derive(vehicle, order=3, cache_dir=tmp_path)
    p = vehicle_parameter_vector(derivation, vehicle)
    for speed in (8.0, 20.0, v_c):
        expected = np.array(a_num(speed), dtype=float)
        np.testing.assert_allclose(
            derivation.truncated.linear(speed, p), expected, rtol=1e-10, atol=1e-10 * np.abs(expected).max()
        )


def test_amplitude_error_shrinks_like_lambda(derived):
    derivation, vehicle = derived("tractor_semitrailer", 3)
    prediction = predict(vehicle, order=3, derivation=derivation)
    nf = prediction.normal_form
    p = vehicle_parameter_vector(derivation, vehicle)
    v_c, slope = prediction.critical.speed_mps, prediction.critical.growth_slope_per_m
    lambdas = np.array([0.05, 0.1, 0.2, 0.4, 0.8])
    errors = []
    for lam in lambdas:
        speed = v_c - lam
        r = math.sqrt(slope * lam / nf.K3)
        theta = -math.pi / 2 - np.angle(nf.q[0])
        guess = 2 * r * (nf.q * np.exp(1j * theta)).real
        orbit = periodic_orbit(lambda y, s=speed: derivation.full.rhs(y, s, p), guess, 2 * math.pi / nf.omega)
        predicted = prediction.amplitude_coefficients["semitrailer"] * math.sqrt(lam)
        errors.append(abs(predicted - orbit.amplitude[0]) / orbit.amplitude[0])
        assert np.max(np.abs(orbit.multipliers)) > 1  # the cycle below V_c is unstable
    fit = np.polyfit(np.log(lambdas), np.log(errors), 1)[0]
    # O(lambda): slope 1; +-0.25 for the next order's share over a factor 16 in lambda.
    assert fit == pytest.approx(1.0, abs=0.25)
    assert errors[0] < 0.05
    # Calibrated (issue 16): measured (2026-12-15) slope 1.011 and errors 1.91e-3 .. 3.16e-2
    # (the O(lambda) term, deterministic); 0.05 in the slope, 1.3x in the error at lambda = 0.05.
    assert fit == pytest.approx(1.0, abs=0.05)
    assert errors[0] < 2.5e-3


def test_cli_predict_json_contract(tmp_path):
    import os

    env = {**os.environ, "COMBISTAB_CACHE": str(tmp_path)}
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "combistab.scenarios",
            "predict",
            str(bundled_vehicle()),
            "--order",
            "5",
            "--json",
        ],
        capture_output=True,
        text=True,
        env=env,
    )
    assert run.returncode == 0, run.stderr
    doc = json.loads(run.stdout)
    for key in (
        "vehicle",
        "order",
        "critical_speed_mps",
        "speed_range_mps",
        "instability",
        "frequency_rad_s",
        "growth_slope_per_m",
        "hopf",
        "K3",
        "l1",
        "normalization",
        "amplitude_coefficient_rad",
        "K5",
        "fold_speed_mps",
        "fold_amplitude_rad",
    ):
        assert key in doc
    assert doc["instability"] == "flutter" and doc["hopf"] == "subcritical"
    assert set(doc["amplitude_coefficient_rad"]) == {"semitrailer"}
    assert doc["l1"] == pytest.approx(doc["K3"] / doc["frequency_rad_s"], rel=1e-12)
    # The value, against the hand-derived linear model of the same two-unit vehicle and its
    # Routh-Hurwitz root (the default tractor-semitrailer has the same structure: two tractor
    # axles, one trailer axle). 1e-8: both are roots of the same linear model.
    from scipy.optimize import brentq

    V, a_hand = hand_linear_model(parameter_values(load_vehicle_default()))
    lam = sympy.Symbol("lam")
    a4, a3, a2, a1, a0 = a_hand.charpoly(lam).all_coeffs()
    hurwitz = sympy.lambdify(V, a3 * a2 * a1 - a4 * a1**2 - a0 * a3**2)
    assert doc["critical_speed_mps"] == pytest.approx(brentq(hurwitz, 15.0, 35.0, xtol=1e-12), rel=1e-8)
    text = subprocess.run(
        [sys.executable, "-m", "combistab.scenarios", "predict", str(bundled_vehicle())],
        capture_output=True,
        text=True,
        env=env,
    )
    assert text.returncode == 0 and "flutter at V_c = " in text.stdout and "subcritical" in text.stdout
    bad = subprocess.run(
        [
            sys.executable,
            "-m",
            "combistab.scenarios",
            "predict",
            str(bundled_vehicle()),
            "--sweep",
            "units[7].cm_x_m=1:2:3",
        ],
        capture_output=True,
        text=True,
        env=env,
    )
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert "units[7].cm_x_m: (missing): the file has no key units[7]" in bad.stderr


def test_order5_branch_beats_order3_against_shooting(derived):
    derivation3, vehicle = derived("tractor_semitrailer", 3)
    derivation5, _ = derived("tractor_semitrailer", 5)
    third = predict(vehicle, order=3, derivation=derivation3)
    fifth = predict(vehicle, order=5, derivation=derivation5)
    p = vehicle_parameter_vector(derivation5, vehicle)
    nf = fifth.normal_form
    v_c = fifth.critical.speed_mps
    lambdas = np.array([0.2, 0.4, 0.8])
    errors3, errors5 = [], []
    for lam in lambdas:
        speed = v_c - lam
        (small,) = [a["semitrailer"] for a in fifth.amplitudes(speed)][:1]
        r = small / (2 * abs(nf.q[0]))
        theta = -math.pi / 2 - np.angle(nf.q[0])
        guess = 2 * r * (nf.q * np.exp(1j * theta)).real
        orbit = periodic_orbit(
            lambda y, s=speed: derivation5.full.rhs(y, s, p), guess, 2 * math.pi / nf.omega
        )
        exact = orbit.amplitude[0]
        errors3.append(abs(third.amplitude_coefficients["semitrailer"] * math.sqrt(lam) - exact) / exact)
        errors5.append(abs(small - exact) / exact)
    # Both errors are O(lambda) (K3 and the eigenvector are taken at V_c, and y = 2 Re(z q) drops
    # the centre manifold's O(r^3) terms), but the K5 r^5 term removes most of the order-3
    # error: measured about 16x smaller here (0.05 % vs 0.8 % at lambda = 0.2). Requiring 5x
    # fails for K5 = 0 (no gain), for the wrong sign of K5 (about 2x worse) or for a factor-2
    # error in it.
    assert all(5 * e5 < e3 for e5, e3 in zip(errors5, errors3, strict=True)), (errors3, errors5)
    # Calibrated (issue 16): measured (2026-12-15) e3 / e5 = 15.6, 18.4, 30.9 and e5 = 4.9e-4,
    # 8.4e-4, 1.02e-3 at lambda = 0.2, 0.4, 0.8; 10x and 1.5x of e5.
    assert all(10 * e5 < e3 for e5, e3 in zip(errors5, errors3, strict=True)), (errors3, errors5)
    assert all(e5 < 1.5 * m for e5, m in zip(errors5, (4.9e-4, 8.4e-4, 1.02e-3), strict=True)), errors5
