"""The compiled C model against the generated NumPy code, and the native engine on each."""

import shutil

import numpy as np
import pytest
from combistab.derive import CompiledRHS, vehicle_parameter_vector
from combistab.engines import make_engine

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed")


@pytest.mark.parametrize("stem", ["tractor_semitrailer", "a_double"])
def test_compiled_rhs_matches_generated_python(stem, derived, rng):
    derivation, vehicle = derived(stem, 3)
    compiled = CompiledRHS(derivation)
    p = vehicle_parameter_vector(derivation, vehicle)
    n = len(derivation.states)
    for _ in range(20):
        y = rng.normal(size=n) * 0.3
        V = float(rng.uniform(5.0, 40.0))
        expected = derivation.full.rhs(y, V, p)
        # 1e-12 relative: the same expressions and pivoted LU; only the operation order differs.
        tolerance = 1e-12 * np.max(np.abs(expected))
        assert np.max(np.abs(compiled(y, V, p) - expected)) <= tolerance
        assert np.max(np.abs(compiled.bound(V, p)(y) - expected)) <= tolerance


def test_compiled_rhs_checks_shapes(derived):
    derivation, vehicle = derived("tractor_semitrailer", 3)
    compiled = CompiledRHS(derivation)
    with pytest.raises(ValueError, match=r"y must have shape \(4,\), got \(3,\)"):
        compiled(np.zeros(3), 20.0, vehicle_parameter_vector(derivation, vehicle))


def test_bound_function_returns_fresh_arrays(derived):
    # solve_ivp keeps earlier stage values: a reused output buffer would corrupt them.
    derivation, vehicle = derived("tractor_semitrailer", 3)
    f = CompiledRHS(derivation).bound(20.0, vehicle_parameter_vector(derivation, vehicle))
    first = f(np.array([0.1, 0.0, 0.0, 0.0]))
    kept = first.copy()
    f(np.array([-0.2, 0.1, 0.0, 0.3]))
    assert np.array_equal(first, kept)


def test_native_engine_compiled_and_python_agree(derived):
    _, vehicle = derived("tractor_semitrailer", 3)
    y0 = np.array([0.05, 0.0, 0.0, 0.0])
    runs = [make_engine("native", vehicle, rhs=kind).run(24.0, y0, 20.0) for kind in ("compiled", "python")]
    # Both integrate to rtol 1e-10 with the same step sequence up to round-off in f (1e-16
    # relative): the articulation angles agree far below the integration tolerance x amplitude.
    assert np.max(np.abs(runs[0].state("phi_1") - runs[1].state("phi_1"))) < 1e-10
    with pytest.raises(ValueError, match=r"Invalid rhs 'fortran'\. Valid values: \['compiled', 'python'\]"):
        make_engine("native", vehicle, rhs="fortran")
