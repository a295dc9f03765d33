"""The independent engines against each other and against the predictions, on the default vehicle.

native (SciPy on derive/'s generated equations), exudyn and mujoco (each built from the vehicle
file and the tyre plug-in alone) share nothing but the vehicle file and the tyre law.
"""

from __future__ import annotations

import numpy as np
import pytest
from combistab.derive import predict
from combistab.engines import CROSS_CHECK_ENGINES, make_engine, onset_speed
from combistab.scenarios import bundled_vehicle, load_vehicle


@pytest.fixture(scope="module")
def vehicle():
    return load_vehicle(bundled_vehicle())


@pytest.fixture(scope="module")
def engines(vehicle):
    return {name: make_engine(name, vehicle) for name in CROSS_CHECK_ENGINES}


@pytest.mark.parametrize("name", CROSS_CHECK_ENGINES)
def test_onset_speed_within_a_tenth_of_a_percent_of_the_prediction(engines, vehicle, name):
    predicted = predict(vehicle, order=3).critical.speed_mps
    onset = onset_speed(engines[name], predicted)
    # The 0.1 %. Measured: native and mujoco -1.3e-8, exudyn -1.2e-7 relative.
    assert abs(onset.onset_speed_mps - predicted) / predicted < 1e-3
    # The search's own uncertainty (fit error over the slope, plus the last bracket) is far below.
    assert onset.uncertainty_mps < 1e-3 * predicted
    # Calibrated (issue 16): within 3 of the search's own uncertainty in every engine (measured
    # 2026-12-15: |onset - V_c| = 0.008 (native, mujoco) and 0.077 (exudyn) of its 3.8e-5 m/s)...
    assert abs(onset.onset_speed_mps - predicted) <= 3 * onset.uncertainty_mps
    # ...and within 10x of the measured error itself, which is deterministic: -1.25e-8 relative
    # (native, mujoco: the fit's error), -1.20e-7 (exudyn: its integrator's damping at h = 5 ms).
    # Exudyn's yaw inertia x 1.0001 moves its onset by -7.9e-5 relative and fails both.
    measured = {"native": 1.25e-8, "mujoco": 1.26e-8, "exudyn": 1.20e-7}[name]
    assert abs(onset.onset_speed_mps - predicted) / predicted < 10 * measured


def test_exudyn_and_mujoco_agree_with_each_other(engines, vehicle):
    speed, start = 24.0, [0.01, 0.0, 0.0, 0.0]
    runs = {name: engines[name].run(speed, start, 60.0, outputs=False) for name in ("exudyn", "mujoco")}
    # Neither uses the other's equations: the bound is the 1e-5 rad, with exudyn's own
    # generalized-alpha error at 5 ms (3.6e-6 rad vs native) the larger part of the difference.
    difference = np.max(np.abs(runs["exudyn"].state("phi_1") - runs["mujoco"].state("phi_1")))
    assert difference < 1e-5
    # Calibrated (issue 16): the difference is exudyn's step error and nothing else. Its
    # integrator is second order, so e(h) = 4/3 |y_h - y_{h/2}| (measured: equal to the
    # difference from native to 4 digits, ratio 1.0000; mujoco's own error is 3.8e-10 rad). 5 %
    # of the estimate plus 2e-9 rad for mujoco's error (see test_engines_mujoco.py).
    half_step = make_engine("exudyn", vehicle, step_s=engines["exudyn"].step_s / 2)
    own_error = 4 / 3 * np.max(
        np.abs(runs["exudyn"].state("phi_1") - half_step.run(speed, start, 60.0, outputs=False).state("phi_1"))
    )
    assert difference <= 1.05 * own_error + 2e-9


@pytest.mark.slow
def test_fig5_thresholds_agree_across_engines(vehicle):
    from combistab.scenarios._fig5 import fig5

    study = fig5(vehicle, lambda_mps=-2.0, engines=CROSS_CHECK_ENGINES)
    thresholds = [e.threshold for e in study.engines]
    assert all(t is not None and t.converged for t in thresholds)
    # Each bracket holds the threshold to 0.2 % (the bisection's rtol); brackets of engines that
    # agree to 1e-5 rad must overlap.
    assert max(t.decays_rad for t in thresholds) <= min(t.grows_rad for t in thresholds)
    # And the threshold is the unstable cycle's amplitude to O(a^2) (see test_engines_threshold.py).
    for t in thresholds:
        assert t.threshold_rad == pytest.approx(study.cycle_rad, rel=3e-2)
        # Calibrated (issue 16): 5e-3, 6x the measured +8.0e-4 in every engine (2026-12-15: the
        # three engines bisect to the same bracket, 1.9e-3 wide).
        assert t.threshold_rad == pytest.approx(study.cycle_rad, rel=5e-3)
