"""K3 in closed form (symbolic, no eigen-solver) against the numerical normal form."""

from __future__ import annotations

import pytest
from combistab.derive import (
    form_kane_equations,
    k3_closed_form,
    parameter_values,
    predict,
    truncate,
    vehicle_model,
)
from combistab.scenarios import bundled_vehicle, load_vehicle


def test_closed_form_k3_equals_numerical_k3(derived):
    derivation, vehicle = derived("tractor_semitrailer", 3)
    closed = k3_closed_form(truncate(form_kane_equations(vehicle_model(vehicle)), 3))
    assert closed.speed.name == "V" and any(str(s) == "omega" for s, _ in closed.definitions)
    for cm_x in (-6.596, -6.0):
        loaded = load_vehicle(bundled_vehicle(), overrides={"units[1].cm_x_m": cm_x})
        prediction = predict(loaded, order=3, derivation=derivation)
        value = closed.evaluate(parameter_values(loaded), prediction.critical.speed_mps)
        # 1e-8: the closed form is evaluated in 30-digit arithmetic; the numerical K3 carries the
        # rounding of two eigen-solves and of V_c (found to 1e-10 m/s).
        assert value == pytest.approx(prediction.normal_form.K3, rel=1e-8)


def test_closed_form_needs_two_units(derived):
    _, vehicle = derived("a_double", 3)
    with pytest.raises(ValueError, match="two-unit vehicle"):
        k3_closed_form(truncate(form_kane_equations(vehicle_model(vehicle)), 3))
