"""The lateral modes (damping ratio, frequency, shape per unit) against independent truths: the
textbook single-track model in closed form and the tests' independent Newton-Euler model
(tests/independent_model.py: its own equations, its Jacobian a complex step)."""

from __future__ import annotations

import math

import independent_model as im
import numpy as np
import pytest
from combistab.derive import vehicle_modal_analysis
from combistab.scenarios import bundled_vehicle, load_vehicle, vehicle_from_mapping
from test_derive_single_track import TRUCK  # an understeering rigid truck: oscillatory yaw mode


@pytest.mark.parametrize("speed", [15.0, 27.78, 40.0])
def test_a_single_units_mode_is_the_single_track_models(speed):
    # A = [[-(Cf + Cr)/(m V), -(a Cf - b Cr)/(m V) - V], [-(a Cf - b Cr)/(I V), -(a^2 Cf + b^2 Cr)/(I V)]]
    # (test_derive_single_track.py); lambda^2 - tr lambda + det = 0, so omega_n = sqrt(det),
    # zeta = -tr / (2 omega_n), f = sqrt(det - tr^2 / 4) / (2 pi).
    m, inertia, a, b, c_front, c_rear = 12000.0, 60000.0, 2.0, 3.0, 2 * 150000.0, 4 * 150000.0
    a11 = -(c_front + c_rear) / (m * speed)
    a12 = -(a * c_front - b * c_rear) / (m * speed) - speed
    a21 = -(a * c_front - b * c_rear) / (inertia * speed)
    a22 = -(a**2 * c_front + b**2 * c_rear) / (inertia * speed)
    trace, determinant = a11 + a22, a11 * a22 - a12 * a21
    assert determinant > trace**2 / 4  # oscillatory at these speeds
    analysis = vehicle_modal_analysis(vehicle_from_mapping(TRUCK, source="truck"), speed)
    (mode,) = analysis.modes
    # The derived A equals the textbook one to 1e-12 (test_derive_single_track.py); eigenvalues
    # of a 2x2 matrix by LAPACK against the closed form: rounding, ~1e-15.
    assert mode.damping_ratio == pytest.approx(-trace / (2 * math.sqrt(determinant)), rel=1e-10)
    assert mode.frequency_hz == pytest.approx(
        math.sqrt(determinant - trace**2 / 4) / (2 * math.pi), rel=1e-10
    )
    assert mode.shape == ((1.0, 0.0),) and analysis.damping_ratio_min == mode.damping_ratio
    # A single unit does not flutter: no zero-damping speed.
    assert analysis.zero_damping_speed_mps is None


def independent_modes(matrix: np.ndarray, n_units: int) -> list[tuple[float, float, list[complex]]]:
    """(damping ratio, frequency [Hz], each unit's yaw rate relative to the largest) per complex
    pair of ``matrix``, least damped first, written out here from the state order
    (phi_1..phi_{N-1}, v, r, dphi_1..dphi_{N-1}): unit i turns at r + dphi_1 + ... + dphi_i."""
    values, vectors = np.linalg.eig(matrix)
    modes = []
    for value, vector in zip(values, vectors.T, strict=True):
        if value.imag <= 1e-9:
            continue
        r_index = n_units
        yaw = [vector[r_index] + sum(vector[r_index + j] for j in range(1, i + 1)) for i in range(n_units)]
        largest = max(yaw, key=abs)
        modes.append((-value.real / abs(value), value.imag / (2 * math.pi), [z / largest for z in yaw]))
    return sorted(modes, key=lambda mode: mode[:2])


@pytest.mark.parametrize("stem", ["tractor_semitrailer", "a_double", "a_triple"])
@pytest.mark.parametrize("speed", [20.0, 27.78])
def test_modes_are_the_independent_models(stem, speed):
    ours = vehicle_modal_analysis(load_vehicle(bundled_vehicle(stem)), speed).modes
    units = im.read_units(bundled_vehicle(stem))
    theirs = independent_modes(im.jacobian(units, speed), len(units))
    assert len(ours) == len(theirs) >= 1
    for a, (damping, frequency, yaw) in zip(ours, theirs, strict=True):
        # The two A(V) agree to ~1e-12 relative (test_independent_model.py); eigenvalues of
        # well-separated modes move by as much, so 1e-9 leaves a margin of 1000.
        assert a.frequency_hz == pytest.approx(frequency, rel=1e-9)
        assert a.damping_ratio == pytest.approx(damping, rel=1e-9, abs=1e-12)
        # Shapes: each unit's yaw-rate magnitude relative to the largest (1e-7 absolute allows for
        # the conditioning of eigenvectors of the close modes of the long chains), and its phase
        # where the unit moves at all (above 1e-3 of the largest; 1e-4 deg).
        np.testing.assert_allclose([s[0] for s in a.shape], np.abs(yaw), rtol=0, atol=1e-7)
        for (magnitude, phase), z in zip(a.shape, yaw, strict=True):
            if magnitude > 1e-3:
                assert abs((phase - math.degrees(np.angle(z)) + 180) % 360 - 180) < 1e-4


def test_the_zero_damping_speed_is_where_the_least_damped_mode_has_none():
    vehicle = load_vehicle(bundled_vehicle())
    critical = vehicle_modal_analysis(vehicle, 20.0).zero_damping_speed_mps
    at_critical = vehicle_modal_analysis(vehicle, critical)
    # V_c is found to 1e-10 m/s and d zeta / dV there is ~0.05 s/m: zeta(V_c) ~ 5e-12.
    assert abs(at_critical.damping_ratio_min) < 1e-9
    below, above = (vehicle_modal_analysis(vehicle, critical + dv).damping_ratio_min for dv in (-1.0, 1.0))
    assert below > 0 > above


def test_a_bad_speed_is_named():
    with pytest.raises(ValueError, match=r"speed must be a finite number > 0 m/s, got -1\.0"):
        vehicle_modal_analysis(load_vehicle(bundled_vehicle()), -1.0)


def _cli(*args: str):
    import subprocess
    import sys

    return subprocess.run(
        [sys.executable, "-m", "combistab.scenarios", *args], capture_output=True, text=True
    )


def test_the_lateral_command_prints_the_modes_and_its_json_the_documented_keys():
    import json

    file = str(bundled_vehicle("a_double"))
    done = _cli("lateral", file, "--speed", "22.22", "--engines", "none", "--json")
    assert done.returncode == 0, done.stderr
    document = json.loads(done.stdout)
    assert {"vehicle", "speed_mps", "modes", "damping_ratio_min", "zero_damping_speed_mps"} <= set(document)
    expected = vehicle_modal_analysis(load_vehicle(file), 22.22, speed_range_mps=(1.0, 150.0))  # the default
    assert document["damping_ratio_min"] == expected.damping_ratio_min
    assert document["zero_damping_speed_mps"] == expected.zero_damping_speed_mps
    first = document["modes"][0]
    assert set(first) == {"frequency_hz", "damping_ratio", "eigenvalue", "shape"}
    assert [s["unit"] for s in first["shape"]] == ["tractor", "semitrailer1", "dolly", "semitrailer2"]
    text = _cli("lateral", file, "--speed", "22.22", "--engines", "none")
    assert text.returncode == 0 and "least damping ratio: 0.0668" in text.stdout
    assert "zero-damping speed (V_c): 25.804639 m/s" in text.stdout
    bad = _cli("lateral", file, "--speed", "0")
    assert bad.returncode == 2 and bad.stderr.strip() == "--speed 0: must be > 0 m/s"
    absurd = _cli("lateral", file, "--speed", "1e308")  # overflowed A(V): a traceback before
    assert absurd.returncode == 2
    assert absurd.stderr.strip() == "--speed 1e+308: must be <= 1000 m/s (far beyond any road vehicle)"
