"""combistab's Hopf predictions (V_c, d sigma/dV, omega, K3, K5) against the independent model's.

The reference shares nothing with derive/: its equations are tests/independent_model.py's
Newton-Euler balances (not the truncated series), its Jacobian a complex step, its V_c its own
Brent search, its eigenvectors its own, and its multilinear forms C = D^3 f, E = D^5 f are read
off the full nonlinear model by Cauchy integrals on a torus (not by polarization of truncated
monomials). Its K3 and K5 follow from the invariance equation of the centre manifold, written out
in ``hopf_normal_form``'s docstring, for the same normalization as derive/'s (A q = i omega q,
|q| = 1, conj(p).q = 1, conj(p).h21 = 0).

A further check that does not depend on any normalization: the amplitude of the full model's
periodic orbit (shooting) near V_c against 2 |q_1| sqrt(-nu1 / K3).
"""

from __future__ import annotations

import independent_model as im
import numpy as np
import pytest
from combistab.derive import predict
from combistab.engines import periodic_orbit
from combistab.scenarios import bundled_vehicle

SPEEDS = np.arange(5.0, 60.0, 1.0)
"""The speed grid [m/s] on which the first loss of stability is bracketed."""


@pytest.fixture(scope="module")
def normal_forms():
    """stem -> the independent model's NormalForm (about 0.6 s for both vehicles)."""
    stems = ("tractor_semitrailer", "a_double")
    return {stem: im.hopf_normal_form(im.read_units(bundled_vehicle(stem)), SPEEDS) for stem in stems}


@pytest.mark.parametrize("stem", ["tractor_semitrailer", "a_double"])
def test_critical_speed_and_eigenvalue_match_the_independent_model(derived, normal_forms, stem):
    derivation, vehicle = derived(stem, 3)
    prediction = predict(vehicle, order=3, derivation=derivation)
    mine = normal_forms[stem]
    # 1e-10 relative: both refine V_c by Brent's method (to 1e-10 and 1e-12 m/s); measured
    # 1.2e-14 (tractor-semitrailer) and 2.2e-14 (A-double), omega 6e-15 and 3.6e-14.
    assert prediction.critical.speed_mps == pytest.approx(mine.speed, rel=1e-10)
    assert prediction.critical.frequency_rad_s == pytest.approx(mine.omega, rel=1e-10)
    # 2e-9: the reference's slope is a central difference of step 1e-4 m/s; measured 5.3e-11
    # and 1.7e-10 (10x the worst).
    assert prediction.critical.growth_slope_per_m == pytest.approx(mine.growth_slope, rel=2e-9)


@pytest.mark.parametrize("stem", ["tractor_semitrailer", "a_double"])
def test_k3_and_k5_match_the_independent_normal_form(derived, normal_forms, stem):
    derivation, vehicle = derived(stem, 5)
    nf = predict(vehicle, order=5, derivation=derivation).normal_form
    mine = normal_forms[stem]
    # K3: the reference's Cauchy integrals agree with themselves across radii 0.03..0.05 and
    # grids 24..32 to 3.5e-12 (tractor-semitrailer) and 5e-11 (A-double); against combistab
    # measured 2.6e-13 and 1.0e-10. 1e-8 is 100x the worst. (K3 doubled fails by 100 %.)
    assert nf.K3 == pytest.approx(mine.K3, rel=1e-8)
    # K5: the fifth-order coefficients are the noisiest (rounding / radius^5): the reference
    # varies by 1.7e-9 across radii and grids on the tractor-semitrailer (6e-12 on the
    # A-double); against combistab measured 3.8e-10 and 1.6e-11. 2e-8 is 10x the reference's own
    # spread; the 14 % K5 error fails by 7 decades.
    assert nf.K5 == pytest.approx(mine.K5, rel=2e-8)
    # |q_i|, which scales every predicted amplitude; measured 3e-14.
    assert abs(nf.q) == pytest.approx(abs(mine.q), abs=1e-12)


def test_k3_matches_the_cycle_amplitude_from_shooting(derived):
    """The unstable cycle of the tractor-semitrailer's independent full equations just below V_c.

    On the cycle phi_1 oscillates with amplitude A = 2 |q_1| r (1 + O(r^2)), r^2 = -nu1 / K3,
    nu1 = (d sigma / dV)(V - V_c) + O((V - V_c)^2), so A^2 = a1 (V - V_c) + a2 (V - V_c)^2 + ...
    with a1 = -4 |q_1|^2 (d sigma / dV) / K3: K3 from the cycles alone, whatever the normal
    form's coordinates (only |q| = 1 defines its scale). Two orbits, at V_c - 0.02 and
    V_c - 0.04 m/s, fix a1 and a2 (about 3 s).
    """
    derivation, vehicle = derived("tractor_semitrailer", 3)
    k3 = predict(vehicle, order=3, derivation=derivation).normal_form.K3
    units = im.read_units(bundled_vehicle("tractor_semitrailer"))
    mine = im.hopf_normal_form(units, SPEEDS)
    offsets = np.array([-0.02, -0.04])  # V - V_c [m/s]
    squares = []
    for offset in offsets:
        speed = mine.speed + offset
        r = np.sqrt(-mine.growth_slope * offset / mine.K3)
        # On the section phi_1 = 0, rising: y = 2 r Re(q exp(i theta)), theta = -arg q_1 - pi / 2.
        guess = 2 * r * np.real(mine.q * np.exp(-1j * (np.angle(mine.q[0]) + np.pi / 2)))
        orbit = periodic_orbit(
            lambda y, speed=speed: im.state_derivative(units, speed, y),
            guess,
            2 * np.pi / mine.omega,
            rtol=1e-9,
            atol=1e-11,
            tolerance=1e-9,
        )
        squares.append(orbit.amplitude[0] ** 2)
    a1, _ = np.linalg.solve(np.column_stack([offsets, offsets**2]), squares)
    k3_from_cycles = -4 * abs(mine.q[0]) ** 2 * mine.growth_slope / a1
    # Measured 2.3e-6 from combistab's K3 (2.7e-6 at rtol 1e-10; the cubic term left out of the
    # fit: a least-squares fit over five cycles out to V_c - 0.2 m/s moves K3 by 1e-5 without it,
    # by 2e-8 with it). 3e-5 is 10x the measured; K3 doubled fails by 50 %.
    assert k3 == pytest.approx(k3_from_cycles, rel=3e-5)
