"""Per-tyre stiffness and friction laws at hand-computed points."""

from __future__ import annotations

import math

import pytest
from combistab.scenarios import (
    STIFFNESS_LAWS,
    ConstantStiffness,
    LinearFriction,
    QuadraticStiffness,
    SineAtanStiffness,
)


def test_registry_names_are_the_file_format_names():
    assert sorted(STIFFNESS_LAWS) == ["constant", "quadratic", "sine-atan"]


def test_laws_at_hand_points():
    # rel 1e-15 / 1e-14: one or two roundings of double arithmetic (sin/atan add ~1 ulp each).
    assert ConstantStiffness(1.5e5)(12345.0) == 1.5e5
    # c1 Fz - c2 Fz^2 at Fz = 20 kN: 8 * 2e4 - 1e-4 * 4e8 = 1.6e5 - 4e4
    assert QuadraticStiffness(8.0, 1e-4)(2e4) == pytest.approx(1.2e5, rel=1e-15)
    # sin(2 atan(1)) = 1: the sine-atan law peaks at a3 where Fz = a4.
    assert SineAtanStiffness(171887.0, 50000.0)(50000.0) == pytest.approx(171887.0, rel=1e-15)
    # sin(2 atan(x)) = 2x / (1 + x^2); at Fz = a4 / 2: 0.8 a3
    assert SineAtanStiffness(171887.0, 50000.0)(25000.0) == pytest.approx(0.8 * 171887.0, rel=1e-14)
    assert LinearFriction(0.9, 4e-6)(25000.0) == pytest.approx(0.8, rel=1e-15)
    assert math.isclose(LinearFriction(0.5, 0.0)(1e9), 0.5)
