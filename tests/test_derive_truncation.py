"""Truncated coefficients against the full generated equations, by independent numerics.

Truth: the Taylor coefficients of g(eps) = f(eps z) along random directions z, from the Cauchy
integral on a circle in the complex eps plane (the generated full f accepts complex states), so
no finite-difference truncation enters: g_k = (1 / (M rho^k)) sum_j g(rho w^j) w^(-jk), w =
exp(2 pi i / M). The degree-k part of the truncated f at z must equal g_k for k <= order.
"""

from __future__ import annotations

import numpy as np
import pytest
from combistab.derive import derive, parameter_values
from combistab.scenarios._vehicle_chain import chain_vehicle

SAMPLES = 64  # points on the circle: aliasing error ~ (rho / R)^64, far below rounding


def taylor_coefficients(f, z, rho, order):
    """(g_0..g_order of g(eps) = f(eps z), each (n,); max |g| on the circle |eps| = rho)."""
    w = np.exp(2j * np.pi * np.arange(SAMPLES) / SAMPLES)
    values = np.array([f(rho * wj * z) for wj in w])  # (SAMPLES, n)
    coefficients = [(values * w[:, None] ** (-k)).mean(axis=0) / rho**k for k in range(order + 1)]
    return coefficients, np.max(np.abs(values))


def degree_part(derivation, z, degree, V, p):
    a, b, c = derivation.truncated.coefficients(V, p)
    matrix = {1: a, 3: b, 5: c}.get(degree)
    if matrix is None or matrix.shape[1] == 0:
        return np.zeros(len(z))
    return matrix @ derivation.truncated.monomial_vector(z, degree)


CASES = [("tractor_semitrailer", 3), ("tractor_semitrailer", 5), ("a_double", 3), ("a_double", 5)]


@pytest.mark.parametrize(("stem", "order"), CASES, ids=[f"{s}-order{o}" for s, o in CASES])
def test_coefficients_equal_taylor_coefficients_of_full_f(stem, order, derived, rng):
    derivation, vehicle = derived(stem, order)
    nominal = parameter_values(vehicle)
    n = len(derivation.states)
    for _ in range(3):
        p = derivation.parameter_vector({k: v * rng.uniform(0.8, 1.2) for k, v in nominal.items()})
        V = rng.uniform(10.0, 35.0)
        z = rng.normal(size=n)
        # rho: states of ~0.02 (rad, m/s, rad/s) keep K tan(alpha) well inside the tyre
        # series' radius of convergence (K ~ 5-11, so |K tan alpha| <~ 0.3) at 25 m/s and up;
        # tan(alpha) ~ (lateral velocity) / V, so below 25 m/s the circle shrinks with V (at
        # 11.7 m/s a circle of 0.02 enclosed atan's branch point K tan(alpha) = +-i on the
        # A-double: g_1 off by 50 while exact at 0.01).
        rho = 0.02 * min(1.0, V / 25.0)
        g, bound = taylor_coefficients(lambda y, V=V, p=p: derivation.full.rhs(y, V, p), z, rho, order)
        for k in range(order + 1):
            ours = degree_part(derivation, z, k, V, p)
            # Cauchy's estimate bounds |g_k| by bound / rho^k, and rounding in the circle sum is
            # ~1e-16 of that; 1e-11 of it leaves a 1e5 margin, while a wrong coefficient of
            # relative size 1e-5 of g_5 (itself ~1e-4 of the bound here) would still fail.
            tolerance = 1e-11 * bound / rho**k
            assert np.max(np.abs(ours - g[k].real)) <= tolerance, f"degree {k}"
            assert np.max(np.abs(g[k].imag)) <= tolerance
            if k % 2:
                # Not vacuous: odd coefficients are far above the tolerance.
                assert np.max(np.abs(g[k].real)) > 1e4 * tolerance


@pytest.mark.parametrize(("stem", "order"), CASES, ids=[f"{s}-order{o}" for s, o in CASES])
def test_truncation_error_is_of_order_plus_two(stem, order, derived, rng):
    derivation, vehicle = derived(stem, order)
    p = derivation.parameter_vector(parameter_values(vehicle))
    V = 20.0
    z = rng.normal(size=len(derivation.states))
    eps = np.geomspace(2e-3, 1e-2, 6) if order == 5 else np.geomspace(3e-3, 2e-2, 6)
    errors = [
        np.max(np.abs(derivation.full.rhs(e * z, V, p) - derivation.truncated.rhs(e * z, V, p))) for e in eps
    ]
    slope = np.polyfit(np.log(eps), np.log(errors), 1)[0]
    # The first neglected terms have degree order + 2 (even degrees vanish): slope order + 2;
    # +-0.3 allows the next term's share at the largest eps.
    assert slope == pytest.approx(order + 2, abs=0.3)


@pytest.mark.parametrize("stem", ["tractor_semitrailer", "a_double"])
def test_linear_part_equals_finite_difference_jacobian(stem, derived):
    derivation, vehicle = derived(stem, 3)
    p = derivation.parameter_vector(parameter_values(vehicle))
    n = len(derivation.states)
    for V in (10.0, 25.0, 40.0):
        h = 1e-6
        columns = [
            (derivation.full.rhs(h * e, V, p) - derivation.full.rhs(-h * e, V, p)) / (2 * h)
            for e in np.eye(n)
        ]
        jacobian_fd = np.array(columns).T
        a = derivation.truncated.linear(V, p)
        # Central differences: O(h^2) truncation (~1e-12) plus rounding ~1e-16 / h = 1e-10
        # relative to the largest entry; eigenvalues of a well-separated spectrum move as much.
        assert np.max(np.abs(a - jacobian_fd)) <= 1e-7 * np.max(np.abs(a))
        ours = np.sort_complex(np.linalg.eigvals(a))
        reference = np.sort_complex(np.linalg.eigvals(jacobian_fd))
        assert np.max(np.abs(ours - reference)) <= 1e-6 * np.max(np.abs(reference))
        np.testing.assert_allclose(
            derivation.truncated.linear(V, p), derivation.truncated.coefficients(V, p)[0]
        )
        # The generated analytic Jacobian at the equilibrium is A itself.
        np.testing.assert_allclose(
            derivation.full.jacobian(np.zeros(n), V, p), a, rtol=1e-12, atol=1e-12 * np.abs(a).max()
        )


def test_jacobian_matches_central_differences(derived, rng):
    derivation, vehicle = derived("a_double", 3)
    p = derivation.parameter_vector(parameter_values(vehicle))
    n = len(derivation.states)
    for _ in range(5):
        y = rng.normal(size=n) * 0.2
        V = rng.uniform(10.0, 35.0)
        h = 1e-5
        # Central differences, independent of the complex step the generated jacobian uses:
        # error h^2/6 |d3f|, about 1e-11 relative, plus rounding eps |f| / h, about 1e-11
        # relative; 1e-7 leaves room for the stiff (large third derivative) tyre terms.
        rhs = derivation.full.rhs
        reference = np.array([(rhs(y + h * e, V, p) - rhs(y - h * e, V, p)) / (2 * h) for e in np.eye(n)]).T
        np.testing.assert_allclose(
            derivation.full.jacobian(y, V, p), reference, rtol=1e-7, atol=1e-7 * np.abs(reference).max()
        )


# -- six units: tractor, semitrailer, two dolly + semitrailer pairs (scenarios/_vehicle_chain.py)

SIX_UNIT_EPS = {3: np.geomspace(1e-3, 6e-3, 6), 5: np.geomspace(1.5e-3, 8e-3, 6)}
"""Amplitudes for the slope at 6 units, lower than the bundled vehicles' (3e-3..2e-2 at order 3):
a rear unit's slip angle adds up the articulation angles ahead of it, so the next neglected term
overtakes sooner. Measured along random directions (local slopes over 12 amplitudes from 3e-4 to
4e-2): at order 3 the slope stays >= 4.87 up to 6e-3 and falls to 4.4 at 1.5e-2; at order 5 it
stays >= 6.87 up to 8e-3, and below 1.4e-3 the difference reaches its round-off floor (~2e-13
of |f|, the truncated form's large coefficients cancelling) and the slope drops."""


def truncation_error_slope(derivation, p, eps, rng) -> float:
    """Slope of log max |full f - truncated f| over log eps along a random direction, at 20 m/s."""
    V = 20.0
    z = rng.normal(size=len(derivation.states))
    errors = [
        np.max(np.abs(derivation.full.rhs(e * z, V, p) - derivation.truncated.rhs(e * z, V, p))) for e in eps
    ]
    return float(np.polyfit(np.log(eps), np.log(errors), 1)[0])


@pytest.mark.parametrize(
    "order", [3, pytest.param(5, marks=pytest.mark.slow)], ids=lambda order: f"order{order}"
)
def test_truncation_error_is_of_order_plus_two_at_six_units(order, derivation_cache, rng):
    # Cold derivation of the 12-state chain (2 shared cores, loaded): order 3 5 s (shared with
    # the 6-unit independent-model test through the session cache), order 5 51 s, hence slow.
    vehicle = chain_vehicle(6)
    derivation = derive(vehicle, order=order, cache_dir=derivation_cache)
    p = derivation.parameter_vector(parameter_values(vehicle))
    for _ in range(4):
        # The first neglected terms have degree order + 2 (even degrees vanish); +-0.3 as for the
        # bundled vehicles, for the next term's share at the largest eps; every direction must show it.
        slope = truncation_error_slope(derivation, p, SIX_UNIT_EPS[order], rng)
        assert slope == pytest.approx(order + 2, abs=0.3)
