"""The Schallamach-Turner plug-in against independent truths.

Truths used: eqn (1) of Sayers & Stribersky evaluated literally in 50-digit arithmetic (mpmath),
the closed-form Taylor series and derivative of the law worked out by hand (see the docstring of
combistab.engines._schallamach_turner), SymPy's own series/limit/diff of the symbolic form.
"""

from __future__ import annotations

import itertools
import math

import mpmath
import numpy as np
import pytest
import sympy as sp
from combistab.engines import TYRE_MODELS, SchallamachTurner, TyreModel, tyre_model

MODEL = SchallamachTurner()
# A loaded truck tyre pair: Q = 27 kN, C = 144 kN/rad, mu = 0.79 (the default tractor's steer
# wheel in `combistab loads`), so K = pi C / (4 mu Q) ~ 5.3.
Q, C, MU = 27_031.0, 143_820.0, 0.792
K = math.pi * C / (4 * MU * Q)


def eqn1(tan_alpha: float, load: float, stiffness: float, mu: float) -> mpmath.mpf:
    """Eqn (1) of the paper as printed, in 50-digit arithmetic; valid for K |tan alpha| <= 1."""
    with mpmath.workdps(50):
        t, q, c, m = (mpmath.mpf(v) for v in (tan_alpha, load, stiffness, mu))
        k = mpmath.pi * c / (4 * m * q)
        ratio = 2 * k * t / (1 + k**2 * t**2)
        return m * q / mpmath.pi * (ratio + mpmath.asin(ratio))


def test_registry_selects_by_name_and_lists_valid_names():
    assert tyre_model("schallamach-turner") is TYRE_MODELS["schallamach-turner"]
    assert isinstance(tyre_model("schallamach-turner"), TyreModel)
    with pytest.raises(
        ValueError, match=r"Invalid tyre model 'magic'\. Valid names: \['schallamach-turner'\]"
    ):
        tyre_model("magic")


def test_equals_paper_eqn1_in_adhesion_range(rng):
    # Points spread over K|tan alpha| <= 1, both signs, plus the end points exactly.
    x = np.concatenate([rng.uniform(-1.0, 1.0, 500), [-1.0, 0.0, 1.0, 1e-9]])
    for xi in x:
        t = xi / K
        reference = -eqn1(t, Q, C, MU)  # the format's sign: the force opposes the slip
        value = MODEL.lateral_force(t, Q, C, MU)
        # 1e-12 relative (1e-9 N absolute near t = 0): the law is evaluated in double precision
        # (error ~1e-15 relative) against a 50-digit reference, so this leaves 1000x headroom.
        assert abs(value - float(reference)) <= 1e-12 * abs(float(reference)) + 1e-9


def test_odd_in_tan_slip(rng):
    t = rng.uniform(-50.0, 50.0, 1000)
    # Exactly odd: atan and sin are odd in IEEE arithmetic, so the two sides agree bit for bit.
    np.testing.assert_array_equal(MODEL.lateral_force(-t, Q, C, MU), -MODEL.lateral_force(t, Q, C, MU))


def test_symbolic_slope_series_limit_and_derivative():
    t, q, c, mu = sp.symbols("t Q C mu", positive=True)
    s = MODEL.lateral_force(t, q, c, mu)
    k = sp.pi * c / (4 * mu * q)
    # Slope at 0 is -C (magnitude C: the force opposes the slip).
    assert sp.simplify(sp.diff(s, t).subs(t, 0) + c) == 0
    # S = -C t (1 - (2/3) K^2 t^2) + O(t^5): SymPy's series of the law, not our series code.
    cubic = sp.series(s, t, 0, 5).removeO()
    assert sp.simplify(cubic - (-c * t * (1 - sp.Rational(2, 3) * k**2 * t**2))) == 0
    # Tends to -mu Q as tan(alpha) -> infinity.
    # (expand_trig turns sin(2 atan x) into 2x/(1+x^2), which limit() can take.)
    assert sp.simplify(sp.limit(sp.expand_trig(s), t, sp.oo) + mu * q) == 0
    # dS/dt = -C / (1 + K^2 t^2)^2 < 0: strictly monotone in t, so in alpha on (-pi/2, pi/2).
    assert sp.simplify(sp.diff(s, t) + c / (1 + k**2 * t**2) ** 2) == 0


def test_cubic_coefficient_numerically():
    # (S + C t) / t^3 -> (2/3) C K^2 as t -> 0; the next term is -(3/5) C K^4 t^2, so
    # Richardson extrapolation over t and t/2 removes it.
    t = 1e-3 / K
    ratio = lambda h: (MODEL.lateral_force(h, Q, C, MU) + C * h) / h**3  # noqa: E731
    extrapolated = (4 * ratio(t / 2) - ratio(t)) / 3
    expected = 2 / 3 * C * K**2
    # 1e-6 relative: the cancellation S + C t loses ~ 6 digits at K t = 1e-3 (t^3 / t ~ 1e-6).
    assert extrapolated == pytest.approx(expected, rel=1e-6)


def test_series_polynomial_matches_sympy_series():
    t, q, c, mu = sp.symbols("t Q C mu", positive=True)
    exact = MODEL.lateral_force(t, q, c, mu)
    for order in (1, 3, 5, 7):
        ours = MODEL.lateral_force_series(t, q, c, mu, order=order)
        reference = sp.series(exact, t, 0, order + 1).removeO()
        assert sp.simplify(ours - reference) == 0
    with pytest.raises(ValueError, match="order must be a positive integer"):
        MODEL.lateral_force_series(t, q, c, mu, order=0)


def test_series_numeric_converges_inside_radius():
    # Inside K|t| < 1 the Taylor polynomial converges to the law; the truncation error of
    # degree n is O((K t)^(n+2)), so at K t = 0.1 each two more degrees gain ~ 2 digits.
    t = 0.1 / K
    exact = MODEL.lateral_force(t, Q, C, MU)
    errors = [
        abs(MODEL.lateral_force_series(t, Q, C, MU, order=n) - exact) / abs(exact) for n in (1, 3, 5, 7)
    ]
    assert all(b < a * 0.02 for a, b in itertools.pairwise(errors))


def test_saturates_at_mu_q_and_is_monotone():
    # Numerically: |S| -> mu Q with error O((K t)^-3).
    assert MODEL.lateral_force(1e6, Q, C, MU) == pytest.approx(-MU * Q, rel=1e-12)
    alpha = np.linspace(-1.5, 1.5, 20001)  # |alpha| <= 1.5 rad: steps stay above rounding
    force = MODEL.lateral_force(np.tan(alpha), Q, C, MU)
    assert np.all(np.diff(force) < 0)
    assert np.all(np.abs(force) < MU * Q)


def test_symbolic_numpy_and_float_forms_agree(rng):
    t, q, c, mu = sp.symbols("t Q C mu")
    symbolic = MODEL.lateral_force(t, q, c, mu)
    samples = np.column_stack(
        [
            np.tan(rng.uniform(-1.5, 1.5, 1000)),
            rng.uniform(5e3, 1e5, 1000),
            rng.uniform(5e4, 6e5, 1000),
            rng.uniform(0.2, 1.0, 1000),
        ]
    )
    vectorised = MODEL.lateral_force(*samples.T)
    for row, array_value in zip(samples, vectorised, strict=True):
        float_value = MODEL.lateral_force(*(float(v) for v in row))
        symbolic_value = float(symbolic.evalf(30, subs=dict(zip((t, q, c, mu), row, strict=True))))
        # 1e-12 relative: float and array paths differ only in libm vs NumPy rounding, and the
        # symbolic value is evaluated to 30 digits, so all three must agree to ~1e-15.
        assert float_value == pytest.approx(symbolic_value, rel=1e-12)
        assert array_value == pytest.approx(symbolic_value, rel=1e-12)
