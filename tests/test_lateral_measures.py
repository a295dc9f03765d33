"""The steer input and the ISO 14791 / PBS lateral measures: the input table, the peak-ratio rule
on analytic signals, the steer gain and steered motion against the independent Newton-Euler model
(tests/independent_model.py, which has its own steered slip), and the measured figures against
the linear predictions at small amplitude."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import independent_model as im
import numpy as np
import pytest
from combistab.derive import SteerModel, peak_ratio_damping, vehicle_modal_analysis
from combistab.engines import make_engine
from combistab.scenarios import InputFileError, SteerInput, bundled_vehicle, load_vehicle, load_vehicle_text
from combistab.scenarios._lateral_study import Manoeuvres, lateral_study
from scipy.integrate import solve_ivp


def test_the_steer_tables_are_the_pulse_and_sine_formulas():
    t = np.linspace(-0.5, 3.0, 70_001)
    sine = SteerInput.sine(0.01, 0.4)
    exact = np.where((t >= 0) & (t <= 2.5), 0.01 * np.sin(2 * np.pi * 0.4 * t), 0.0)
    # cubic Hermite error <= h^4 max|delta''''| / 384 = 0.005^4 * 0.01 (2 pi 0.4)^4 / 384 = 6.4e-13
    assert np.max(np.abs(sine.angle(t) - exact)) <= 6.5e-13
    pulse = SteerInput.pulse(0.02, 0.5)
    exact = np.where((t >= 0) & (t <= 0.5), 0.02 * np.sin(np.pi * t / 0.5), 0.0)
    # the same bound with (pi / 0.5)^4: 0.005^4 * 0.02 * 1559 / 384 = 5.1e-11
    assert np.max(np.abs(pulse.angle(t) - exact)) <= 5.1e-11
    with pytest.raises(ValueError, match="must end straight ahead"):
        SteerInput.from_knots("bad", 0.01, [0.0, 0.1], [0.0, 0.0])


@pytest.mark.parametrize("zeta, duration", [(0.05, 20.0), (0.3, 4.0)])
def test_peak_ratio_damping_reads_a_damped_oscillation_exactly(zeta, duration):
    # x = e^(-zeta w t) sin(w_d t): successive half-cycle extremes are pi / w_d apart with ratio
    # e^(zeta w pi / w_d), so both PBS formulas give zeta exactly
    w = 2 * np.pi * 0.4
    t = np.arange(0.0, duration, 0.01)
    x = np.exp(-zeta * w * t) * np.sin(w * math.sqrt(1 - zeta**2) * t)
    measured = peak_ratio_damping(t, x, threshold=0.01)
    assert measured.rule == ("A_i/A_i+2" if zeta == 0.05 else "A_i/A_i+1")
    # the parabola through three samples leaves O((w dt)^4) = 4e-8 relative on each peak
    assert measured.damping_ratio == pytest.approx(zeta, rel=1e-6)


def test_a_small_swing_to_the_other_side_first_is_not_the_first_peak():
    # pbs-assess (YawD_solve.m) counts from the first peak whose *signed* value reaches the
    # threshold: a swing against the pulse before the main response (here 1.1 x the threshold)
    # is not A_1. Counted by |value| it would be, with a 5 % cut of a tiny peak (0.183, not 0.2).
    zeta, w, threshold = 0.2, 2 * np.pi * 0.4, 0.05
    t = np.arange(0.0, 20.0, 0.01)
    main = np.exp(-zeta * w * (t - 0.5)) * np.sin(w * math.sqrt(1 - zeta**2) * (t - 0.5))
    x = np.where(t < 0.5, -1.1 * threshold * np.sin(np.pi * t / 0.5), main)
    measured = peak_ratio_damping(t, x, threshold=threshold)
    assert measured.peaks[0][1] > 0.5  # the main response's first peak
    assert measured.damping_ratio == pytest.approx(zeta, rel=1e-6)  # parabola refinement, as above
    mirrored = peak_ratio_damping(t, -x, threshold=threshold, direction=-1.0)
    assert mirrored.damping_ratio == measured.damping_ratio


@pytest.mark.parametrize("stem", ["tractor_semitrailer", "a_double", "nordic_a_double"])
def test_the_steer_gain_is_the_independent_models(stem):
    path = bundled_vehicle(stem)
    model = SteerModel(load_vehicle(path), 24.0)
    units = im.read_units(path)
    n = 2 * len(units)
    # the independent model is analytic in the steer angle too: a complex step gives its E exactly
    independent = im.state_derivative(units, 24.0, np.zeros(n, dtype=complex), 1e-30j).imag / 1e-30
    # both exact to rounding; the terms of E are sums of ~10 products of 1e5-size numbers: 1e-10
    np.testing.assert_allclose(model.e, independent, rtol=1e-10, atol=1e-10 * np.max(np.abs(independent)))


@pytest.mark.parametrize("stem", ["a_double", "nordic_a_double"])
def test_the_linear_lateral_accelerations_are_the_independent_models(stem):
    # a_y of every mass centre is linear in (y, delta) near straight-ahead motion: the rows C, D
    # against the independent Newton-Euler solution's, by complex steps (exact to rounding)
    path = bundled_vehicle(stem)
    model = SteerModel(load_vehicle(path), 25.0)
    units = im.read_units(path)
    n = 2 * len(units)
    h = 1e-30

    def accelerations(y, steer):
        return im.mass_centre_lateral_accelerations(units, 25.0, y, steer).imag / h

    rows = np.array([accelerations(1j * h * e, 0.0) for e in np.eye(n)]).T
    steer_column = accelerations(np.zeros(n, dtype=complex), 1j * h)
    c, d = model.cm_acceleration
    # the terms are ~1e2-1e5 (C), sums of products of 1e5 N loads over 1e4 kg masses: 1e-9
    np.testing.assert_allclose(c[:, :n], rows, rtol=1e-9, atol=1e-9 * np.max(np.abs(rows)))
    np.testing.assert_allclose(d, steer_column, rtol=1e-9, atol=1e-9 * np.max(np.abs(steer_column)))


def test_a_steered_native_run_is_the_independent_models():
    path = bundled_vehicle("tractor_semitrailer")
    units = im.read_units(path)
    vehicle = load_vehicle(path)
    steer = SteerInput.pulse(0.02, 0.5)
    speed, times = 22.0, np.arange(0.0, 8.0 + 1e-9, 0.01)
    result = make_engine("native", vehicle).run(speed, np.zeros(4), 8.0, steer=steer)

    def field(t, z):  # y and unit 0's (psi, X, Y), integrated by the independent model
        y, psi = z[:4], z[4]
        v, r = y[1], y[2]
        pose = [r, speed * math.cos(psi) - v * math.sin(psi), speed * math.sin(psi) + v * math.cos(psi)]
        return np.concatenate([im.state_derivative(units, speed, y, steer.angle(t)), pose])

    reference = solve_ivp(field, (0, 8.0), np.zeros(7), method="DOP853", rtol=1e-11, atol=1e-13, t_eval=times)
    y = reference.y.T
    # both integrate to ~1e-11 relative; the pulse's kinks at 0 and 0.5 s cost each a few steps
    np.testing.assert_allclose(result.x, y[:, :4], atol=1e-9)
    motion = result.motion
    np.testing.assert_allclose(motion.poses[:, 0, 2], y[:, 4], atol=1e-9)
    np.testing.assert_allclose(motion.poses[:, 0, :2], y[:, 5:7], atol=1e-7)  # 176 m travelled
    angles = steer.angle(times)
    accelerations = np.array(
        [
            im.mass_centre_lateral_accelerations(units, speed, s, d)
            for s, d in zip(y[:, :4], angles, strict=True)
        ]
    )
    np.testing.assert_allclose(motion.cm_lateral_acceleration, accelerations, atol=1e-8)
    assert motion.steer_angle.tolist() == angles.tolist()
    steered = result.slip_angle[:, :2]  # the tractor's first axle, L and R
    unsteered = make_engine("native", vehicle)._derivation.full.tyre_outputs(
        result.x[25], speed, make_engine("native", vehicle)._parameters
    )
    assert np.all(np.abs(np.arctan(unsteered[0][:2]) - angles[25] - steered[25]) < 1e-12)


def test_the_rear_units_trail_the_tractors_path_in_the_poses():
    vehicle = load_vehicle(bundled_vehicle("a_double"))
    result = make_engine("native", vehicle).run(20.0, np.zeros(8), 6.0, steer=SteerInput.sine(0.01, 0.4))
    poses = result.motion.poses
    joints = len(vehicle.units) - 1
    np.testing.assert_allclose(np.diff(poses[:, :, 2], axis=1), result.x[:, :joints], atol=1e-14)
    for i in range(1, len(vehicle.units)):  # hitch i from both sides, to rounding of 100 m positions
        front, rear = vehicle.units[i - 1], vehicle.units[i]

        def point(unit, index, x):
            heading = poses[:, index, 2]
            return poses[:, index, :2] + (x - unit.cm_x_m) * np.column_stack(
                [np.cos(heading), np.sin(heading)]
            )

        np.testing.assert_allclose(point(front, i - 1, front.rear_hitch_x_m), point(rear, i, 0.0), atol=1e-10)


def test_at_small_amplitude_the_measures_are_the_linear_predictions():
    vehicle = load_vehicle(bundled_vehicle("nordic_a_double"))
    document = lateral_study(
        vehicle, 27.78, engines=[make_engine("native", vehicle)], manoeuvres=Manoeuvres().scaled(1e-3)
    ).document
    # The goal is 1 %; held tighter here, to what the physics allows: the nonlinear terms
    # grow as the amplitude squared, ~1e-6 relative at 1e-3 of the standard amplitude (measured
    # 1e-7), and native integrates to rtol 1e-10; 1e-5 leaves a margin of 10 and still fails a
    # 1e-3 error in the linear model or the engine's kinematics.
    for key in ("rearward_amplification", "rearward_amplification_yaw_rate"):
        assert document[key]["native"] == pytest.approx(document[key]["linear"], rel=1e-5)
    assert document["offtracking_m"]["native"] == pytest.approx(document["offtracking_m"]["linear"], rel=1e-5)
    measured = document["yaw_damping"]["native"]["damping_ratio"]
    assert measured == pytest.approx(document["yaw_damping"]["linear"]["damping_ratio"], rel=1e-5)


def test_the_engines_agree_on_the_measures():
    # The PBS vehicle at 100 km/h with the standard manoeuvres (nonlinear tyres engaged): the
    # issue's 1e-3 between engines. Measured 7e-5: Exudyn's second-order phase error at 5 ms over
    # the 15 s pulse run; MuJoCo and native agree to 1e-7.
    vehicle = load_vehicle(bundled_vehicle("nordic_a_double"))
    engines = [make_engine(name, vehicle) for name in ("native", "exudyn", "mujoco")]
    document = lateral_study(vehicle, 27.78, engines=engines).document
    for key, value in document["agreement"].items():
        assert value is not None and value <= 1e-3, key
    # and the PBS vehicle passes the rule's yaw damping (peak ratio, every engine) at 100 km/h
    for engine in ("native", "exudyn", "mujoco"):
        assert document["yaw_damping"][engine]["damping_ratio"] >= 0.15
    assert document["pbs"]["yaw_damping"]["passes"] is True
    assert document["yaw_damping"]["mujoco"]["damping_ratio"] == pytest.approx(
        document["yaw_damping"]["native"]["damping_ratio"], rel=1e-6
    )


def test_peak_ratio_damping_is_the_eigenvalue_damping_where_one_mode_dominates():
    # the tractor-semitrailer at 22 m/s: one lightly damped mode (zeta 0.044) far from the other
    # (0.95); the 5 % for such a vehicle
    vehicle = load_vehicle(bundled_vehicle("tractor_semitrailer"))
    document = lateral_study(vehicle, 22.0, manoeuvres=Manoeuvres().scaled(1e-3)).document
    assert document["yaw_damping"]["linear"]["damping_ratio"] == pytest.approx(
        document["damping_ratio_min"], rel=0.05
    )


def test_the_lane_change_steer_makes_the_steered_axle_follow_its_path():
    vehicle = load_vehicle(bundled_vehicle("nordic_a_double"))
    model = SteerModel(vehicle, 27.78)
    lane = model.lane_change(0.4, 1.5)
    response = model.response(lane, 10.0)
    t = response.t
    target = np.where(t <= 2.5, 1.5 * np.sin(2 * np.pi * 0.4 * t), 0.0)
    # the table's one slope per knot cannot hold the kink of delta at t = 2.5 s: over that one
    # step the input is off by <= |jump of delta'| h 4/27, ~1e-3 of the target's amplitude
    assert np.max(np.abs(response.axle_lateral_acceleration[:, 0] - target)) < 2e-3 * 1.5
    assert response.axle_lateral_position[500, 0] == pytest.approx(1.5 / (2 * np.pi * 0.4**2), rel=1e-3)


def test_the_pbs_vehicle_is_stable_at_100_kmh_and_passes_yaw_damping():
    vehicle = load_vehicle(bundled_vehicle("nordic_a_double"))
    analysis = vehicle_modal_analysis(vehicle, 27.78, speed_range_mps=(1.0, 150.0))
    assert analysis.damping_ratio_min > 0.15
    assert analysis.zero_damping_speed_mps > 27.78


STEERED_TRAILER = """
name = "t"
[tyre]
model = "schallamach-turner"
cornering_stiffness = { law = "constant", value_N_per_rad = 100000.0 }
friction = { mu0 = 0.9, mu1_per_N = 0.0 }
[[units]]
name = "truck"
mass_kg = 7600.0
yaw_inertia_kg_m2 = 46000.0
cm_x_m = 0.0
rear_hitch_x_m = -2.0
axles = [ { x_m = 1.1, track_m = 2.6, tyres = 2 }, { x_m = -2.4, track_m = 2.6, tyres = 4, steered = STEER0 } ]
[[units]]
name = "trailer"
front_hitch_carries_load = true
mass_kg = 25400.0
yaw_inertia_kg_m2 = 450000.0
cm_x_m = -6.6
axles = [ { x_m = -7.7, track_m = 2.4, tyres = 8, steered = STEER1 } ]
"""


def test_the_steered_key_is_checked_and_defaults_to_the_first_axle():
    default = load_vehicle(bundled_vehicle("tractor_semitrailer"))
    assert default.steered_axles == (0,)
    chosen = load_vehicle_text(
        STEERED_TRAILER.replace("STEER0", "true").replace("STEER1", "false"), source="t.toml"
    )
    assert chosen.steered_axles == (1,)
    with pytest.raises(InputFileError) as error:
        load_vehicle_text(STEERED_TRAILER.replace("STEER0", "1").replace("STEER1", "true"), source="t.toml")
    text = str(error.value)
    assert "t.toml: units[0].axles[1].steered: 1: must be a boolean (true or false), not an integer" in text
    with pytest.raises(InputFileError) as error:  # a file that steers nothing: refused, not defaulted
        load_vehicle_text(
            STEERED_TRAILER.replace("STEER0", "false").replace("STEER1", "false"), source="t.toml"
        )
    assert "t.toml: units[0].axles: [None, false]: steered = false on every axle that says it" in str(
        error.value
    )
    assert (
        "t.toml: units[1].axles[0].steered: true: only the towing unit's (units[0]) axles are steered" in text
    )


def test_the_lateral_command_prints_every_measure_and_its_json_the_documented_keys():
    file = str(bundled_vehicle("tractor_semitrailer"))
    command = [
        sys.executable,
        "-m",
        "combistab.scenarios",
        "lateral",
        file,
        "--speed",
        "22",
        "--engines",
        "native",
    ]
    done = subprocess.run([*command, "--json"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    document = json.loads(done.stdout)
    keys = {
        "vehicle",
        "speed_mps",
        "modes",
        "damping_ratio_min",
        "zero_damping_speed_mps",
        "yaw_damping",
        "rearward_amplification",
        "frequency_response",
        "rearward_amplification_yaw_rate",
        "offtracking_m",
    }
    assert keys <= set(document)
    assert set(document["yaw_damping"]["native"]) >= {"damping_ratio", "per_unit", "peaks"}
    assert set(document["rearward_amplification"]) == {"frequency_hz", "linear", "native"}
    assert len(document["frequency_response"]["frequency_hz"]) == len(
        document["frequency_response"]["gain_ratio"]
    )
    text = subprocess.run(command, capture_output=True, text=True)
    assert text.returncode == 0 and "rearward amplification" in text.stdout and "offtracking" in text.stdout
    bad = subprocess.run([*command[:-1], "warp"], capture_output=True, text=True)
    assert bad.returncode == 2
    assert (
        bad.stderr.strip()
        == "--engines warp: must be a comma-separated list of native, exudyn, mujoco, or none"
    )


def test_a_run_that_does_not_complete_gives_no_figure_and_says_why():
    vehicle = load_vehicle(bundled_vehicle("tractor_semitrailer"))
    # a budget no run can meet: every engine run times out after its first chunk
    document = lateral_study(vehicle, 22.0, engines=[make_engine("native", vehicle)], budget_s=1e-9).document
    assert document["yaw_damping"]["native"] is None and document["offtracking_m"]["native"] is None
    assert document["rearward_amplification"]["native"] is None
    assert document["yaw_damping"]["linear"] is not None  # the predictions stand
    assert any(note.startswith("native, pulse: timeout: the wall-clock budget") for note in document["notes"])
    assert [run["status"] for run in document["runs"]["native"]] == ["timeout"] * 3
    assert document["pbs"]["yaw_damping"]["from"] == "linear"


def test_above_the_zero_damping_speed_the_measures_say_so_and_no_lane_change_is_invented():
    vehicle = load_vehicle(bundled_vehicle("tractor_semitrailer"))
    document = lateral_study(vehicle, 45.0, manoeuvres=Manoeuvres().scaled(1e-3)).document
    assert document["damping_ratio_min"] < 0
    assert document["notes"][0].startswith("unstable at 45 m/s")
    assert "no open-loop lane change exists" in document["notes"][1]
    assert document["manoeuvres"]["lane_change"] is None and document["offtracking_m"]["linear"] is None
    assert document["yaw_damping"]["linear"]["damping_ratio"] < 0


LATERAL_SCENARIO = """
name = "lat"
vehicle = "VEHICLE"
[lateral]
engines = ["native", "mujoco"]
speeds_mps = [22.0]
budget_s = BUDGET
"""


def test_a_lateral_batch_keeps_a_timed_out_run_and_its_verdict_fails(tmp_path):
    scenario = tmp_path / "lat.toml"
    vehicle = str(bundled_vehicle("tractor_semitrailer"))
    scenario.write_text(LATERAL_SCENARIO.replace("VEHICLE", vehicle).replace("BUDGET", "1e-9"))
    out = tmp_path / "out"
    command = [sys.executable, "-m", "combistab.scenarios"]
    done = subprocess.run([*command, "run", str(scenario), "--out", str(out)], capture_output=True, text=True)
    record = json.loads((out / "runs" / "lateral__V=22.json").read_text())
    assert record["status"] == "timeout", done.stdout + done.stderr
    verdicts = json.loads((out / "verdicts.json").read_text())["verdicts"]
    lateral = [v for v in verdicts if v["kind"] == "lateral_agreement"]
    assert len(lateral) == 4 and all(
        v["pass"] is False and v["note"].startswith("no answer") for v in lateral
    )
    gate = subprocess.run([*command, "check", str(out)], capture_output=True, text=True)
    assert gate.returncode == 3, gate.stdout + gate.stderr
    bad = tmp_path / "bad.toml"
    bad.write_text(
        LATERAL_SCENARIO.replace("VEHICLE", vehicle).replace("BUDGET", "1").replace('"mujoco"', '"truncated"')
    )
    refused = subprocess.run(
        [*command, "run", str(bad), "--out", str(tmp_path / "o2")], capture_output=True, text=True
    )
    assert refused.returncode == 2
    assert "bad.toml: lateral.engines: " in refused.stderr and "engines with a steer input" in refused.stderr


def test_a_duration_whose_last_sample_rounds_past_it_runs():
    # 10.04 s is 1004 samples of 10 ms, but 0.01 * 1004 = 10.040000000000001 > 10.04: the last
    # sample time lay past the duration and solve_ivp refused the time span (a lateral run's
    # lane change at 1 m/s, 2.5 + length / V + 6 s, was the first to hit it)
    vehicle = load_vehicle(bundled_vehicle("tractor_semitrailer"))
    result = make_engine("native", vehicle).run(22.0, np.zeros(4), 10.04, motion=True, outputs=False)
    assert result.status.value == "completed" and result.t[-1] == 10.04 and len(result.t) == 1005


def test_figures_from_outside_the_models_range_and_scaled_manoeuvres_are_not_passed_off():
    # the paper's A-double at 80 km/h saturates its tyres in the standard single sine (K tan alpha
    # 2.5): the figures stand, but the notes and the PBS note say where they come from
    vehicle = load_vehicle(bundled_vehicle("a_double"))
    document = lateral_study(vehicle, 22.0, engines=[make_engine("native", vehicle)]).document
    assert "native, single_sine" in document["outside_range"]
    assert any("native, single_sine: outside the model's range (tyre slip" in n for n in document["notes"])
    assert "from a run outside the model's range" in document["pbs"]["offtracking"]["note"]
    # scaled manoeuvres are not the rules': no PBS judgement, though every figure is there
    pbs = lateral_study(vehicle, 22.0, manoeuvres=Manoeuvres().scaled(0.3)).document["pbs"]
    assert pbs["yaw_damping"]["passes"] is None and pbs["offtracking"]["level"] is None
    assert "not judged: the manoeuvres are not the rules'" in pbs["yaw_damping"]["note"]


def test_a_lane_change_the_last_axle_has_not_finished_gives_no_offtracking():
    # at 1 m/s the last axle is still 0.34 m short of the final position when the run ends: no
    # figure, rather than a negative overshoot judged as level 1
    vehicle = load_vehicle(bundled_vehicle("nordic_a_double"))
    document = lateral_study(vehicle, 1.0).document
    assert document["offtracking_m"]["linear"] is None and document["pbs"]["offtracking"]["level"] is None
    assert any("no offtracking: the last axle stayed" in note for note in document["notes"])


def test_a_lateral_report_shows_a_speed_without_figures_instead_of_failing(tmp_path):
    # at 1 m/s the pulse never reaches the threshold and the lane change does not finish: null
    # yaw damping and offtracking, also for the linear model; the report crashed on them
    scenario = tmp_path / "slow.toml"
    text = LATERAL_SCENARIO.replace("VEHICLE", str(bundled_vehicle("nordic_a_double"))).replace(
        "BUDGET", "60"
    )
    scenario.write_text(text.replace('["native", "mujoco"]', '["native"]').replace("[22.0]", "[1.0, 27.78]"))
    out = tmp_path / "out"
    command = [sys.executable, "-m", "combistab.scenarios", "run", str(scenario), "--out", str(out)]
    done = subprocess.run(command, capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr
    rows = [line for line in (out / "report.md").read_text().splitlines() if line.startswith("| 3.6 |")]
    assert rows == ["| 3.6 | - | - | - | - | 0.002 | 0.002 | - | - | - | - | - |"]
    assert (out / "lateral_damping.png").is_file()
