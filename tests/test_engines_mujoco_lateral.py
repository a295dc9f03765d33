"""Lateral runs of the MuJoCo engine (plugin): a steer angle on the towing unit, the motion it causes.

References: the run without steer (bit-identity), SteerInput.angle (the C table evaluation), the
kinematics of the poses themselves (hitch points, d psi/dt = r, finite differences of positions
against MuJoCo's accelerations, with the difference formulas' error bounds), the wheel velocities
from the states (alpha - delta), and the native engine (derive/'s equations by DOP853 at 1e-10).
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest
from combistab.engines import Status, make_engine
from combistab.engines._mujoco import control_callback, vehicle_mjcf
from combistab.engines._mujoco_plugin import STATE_FIELDS, STEER_NUMERIC, steer_angle_function
from combistab.scenarios import SteerInput, bundled_vehicle, load_vehicle

SPEED = 24.0  # m/s
EPS = np.finfo(float).eps


@pytest.fixture(scope="module")
def vehicle():
    return load_vehicle(bundled_vehicle("tractor_semitrailer"))


@pytest.fixture(scope="module")
def engine(vehicle):
    return make_engine("mujoco", vehicle)


@pytest.fixture(scope="module")
def pulse():
    return SteerInput.pulse(0.01, 0.5)


@pytest.fixture(scope="module")
def steered(engine, pulse):
    """A 5 s run after a 0.01 rad, 0.5 s pulse, from straight ahead."""
    result = engine.run(SPEED, np.zeros(len(engine.state_names)), 5.0, steer=pulse, motion=True)
    assert result.status is Status.COMPLETED
    return result


def _same_run(a, b) -> bool:
    names = ("t", "x", "slip_angle", "tyre_force", "drive_force")
    return all(np.array_equal(getattr(a, k), getattr(b, k)) for k in names)


def test_straight_ahead_with_motion_and_a_zero_table_step_as_the_plain_run(engine, vehicle):
    start = np.array([0.05, 0.1, 0.0, 0.0])  # phi_1 [rad], v [m/s], r, dphi_1
    plain = engine.run(SPEED, start, 3.0)
    with_motion = engine.run(SPEED, start, 3.0, motion=True)
    # A table of zeros: the plugin reads it and steers the wheels by delta = 0 at every stage.
    zero = SteerInput.from_knots("zero", 0.005, np.zeros(11), np.zeros(11))
    zero_table = engine.run(SPEED, start, 3.0, steer=zero)
    # Bit-identical: the same model and steps (no table), or a table whose delta is 0 (the plugin
    # then takes the unsteered branch, exactly as before the steer input existed).
    assert _same_run(plain, with_motion) and _same_run(plain, zero_table)
    assert np.array_equal(with_motion.motion.steer_angle, np.zeros(len(plain.t)))
    motion = with_motion.motion
    n_t = len(plain.t)
    assert motion.poses.shape == (n_t, 2, 3)
    assert motion.cm_lateral_acceleration.shape == (n_t, 2)
    assert motion.axle_lateral_acceleration.shape == (n_t, len(engine.vehicle_axles()))
    # Unit 0's mass centre starts at the origin heading along X; the semitrailer's heading is
    # phi_1 off it (exact: the first sample is the given state).
    assert np.array_equal(motion.poses[0, 0], [0.0, 0.0, 0.0])
    assert motion.poses[0, 1, 2] == pytest.approx(0.05, abs=4 * EPS)


def test_the_callback_variants_refuse_a_steer_input_clearly(vehicle, pulse):
    python = make_engine("mujoco", vehicle, forces="python")
    assert python.lateral is False
    with pytest.raises(ValueError, match="forces='plugin' only, not with forces='python'"):
        python.run(SPEED, np.zeros(4), 1.0, steer=pulse)


def test_poses_agree_with_the_states(steered, vehicle):
    h = steered.t[1] - steered.t[0]
    poses, x = steered.motion.poses, steered.x
    phi, r = x[:, 0], x[:, 2]
    psi0, psi1 = poses[:, 0, 2], poses[:, 1, 2]
    # psi_1 - psi_0 = phi_1: headings from atan2 of the bodies' xmat (entries of size 1, rounded
    # to eps) against the hinge angle: a few eps (measured 2.2e-16 = 1 eps).
    assert np.max(np.abs((psi1 - psi0) - phi)) < 1e-15
    # d psi_0 / dt = r: the central difference of psi_0 is r + h^2/6 r'' + O(h^4); r'' from the
    # second differences of r (1.5 for their own error), plus the differences' rounding.
    central = (psi0[2:] - psi0[:-2]) / (2 * h)
    r_second = np.abs(np.diff(r, 2)) / h**2
    bound = 1.5 * h**2 / 6 * np.max(r_second) + 4 * EPS * np.max(np.abs(psi0)) / h
    error = np.max(np.abs(central - r[1:-1]))
    assert error < bound
    assert bound < 2e-3 * np.max(np.abs(r))  # a meaningful check: a small fraction of r
    # The hitch points coincide: unit 0's rear hitch from its pose, the semitrailer's front hitch
    # (its origin) from its pose; positions up to 120 m, eps of which is 2.7e-14 m (measured 2.8e-14).
    tractor, trailer = vehicle.units
    hitch0 = poses[:, 0, :2] + tractor.rear_hitch_x_m * np.column_stack([np.cos(psi0), np.sin(psi0)])
    hitch1 = poses[:, 1, :2] - trailer.cm_x_m * np.column_stack([np.cos(psi1), np.sin(psi1)])
    assert np.max(np.abs(hitch0 - hitch1)) < 1e-12
    # The tractor's mass centre moves at V along its heading to first order: 5 s, ~120 m.
    assert poses[-1, 0, 0] == pytest.approx(SPEED * 5.0, rel=1e-3)


def _point_lateral_acceleration_by_differences(poses, unit, x_m, cm_x_m, t, kinks):
    """The second central difference of the point (x_m, 0) of ``unit`` (from its pose) along the
    unit's y axis at the samples t[1:-1], the difference formula's error bound, and which of those
    samples it holds at: not at a kink of delta(t) (``kinks`` [s]), where the acceleration has a
    corner (delta' jumps, and with it the tyre forces' rate) and no Taylor bound applies."""
    h = t[1] - t[0]
    psi = poses[:, unit, 2]
    points = poses[:, unit, :2] + (x_m - cm_x_m) * np.column_stack([np.cos(psi), np.sin(psi)])
    second = (points[2:] - 2 * points[1:-1] + points[:-2]) / h**2
    y_axis = np.column_stack([-np.sin(psi[1:-1]), np.cos(psi[1:-1])])
    lateral = np.sum(second * y_axis, axis=1)

    def clear(centres, half_width):
        """Whether a difference centred at ``centres`` spans no kink (in its interior)."""
        return np.all(np.abs(centres[:, None] - np.asarray(kinks)[None, :]) > half_width * h - 1e-9, axis=1)

    # The second difference is x'' + h^2/12 x'''' + O(h^4): x'''' from the fourth differences away
    # from the kinks (twice: their own O(h^2) error, x'''' varying over the window), plus the
    # rounding of positions up to 120 m, 4 eps |x| / h^2 (1e-9 m/s^2).
    fourth = np.abs(np.diff(points, 4, axis=0))[clear(t[2:-2], 2)] / h**4
    bound = 2 * h**2 / 12 * np.max(fourth) + 4 * EPS * np.max(np.abs(points)) / h**2
    return lateral, bound, clear(t[1:-1], 1)


def test_lateral_accelerations_agree_with_finite_differences_of_the_poses(steered, vehicle, pulse):
    poses, motion, t = steered.motion.poses, steered.motion, steered.t
    kinks = [0.0, pulse.duration_s]
    peak = np.max(np.abs(motion.cm_lateral_acceleration))
    assert peak > 0.1  # m/s^2: the pulse turns the vehicle noticeably
    points = [(i, unit.cm_x_m, motion.cm_lateral_acceleration[:, i]) for i, unit in enumerate(vehicle.units)]
    a = 0
    for i, unit in enumerate(vehicle.units):
        for axle in unit.axles:
            points.append((i, axle.x_m, motion.axle_lateral_acceleration[:, a]))
            a += 1
    for i, x_m, theirs in points:
        ours, bound, valid = _point_lateral_acceleration_by_differences(
            poses, i, x_m, vehicle.units[i].cm_x_m, t, kinks
        )
        assert np.count_nonzero(~valid) == 1  # only the difference centred on the pulse's end
        assert np.max(np.abs(ours - theirs[1:-1])[valid]) < bound
        assert bound < 1e-3 * peak  # the check resolves the acceleration to 0.1 %


def test_a_left_pulse_yaws_left_first_and_leaves_no_trace_in_the_engine(engine, vehicle, steered, pulse):
    r = steered.state("r")
    first = np.flatnonzero(np.abs(r) > 1e-9)[0]  # rad/s: above rounding
    assert r[first] > 0.0
    assert np.max(r) > 1e-3  # rad/s: a real turn (0.01 rad at 24 m/s)
    # The steer angle reported is the input's at the samples; the vehicle ends up to the left.
    assert np.array_equal(steered.motion.steer_angle, pulse.angle(steered.t))
    assert steered.motion.poses[-1, 0, 1] > 0.5  # m
    start = np.array([0.02, 0.0, 0.0, 0.0])
    after = engine.run(SPEED, start, 2.0, motion=True)
    fresh = make_engine("mujoco", vehicle).run(SPEED, start, 2.0, motion=True)
    assert _same_run(after, fresh)
    assert np.array_equal(after.motion.poses, fresh.motion.poses)
    assert np.array_equal(after.motion.cm_lateral_acceleration, fresh.motion.cm_lateral_acceleration)


def test_the_plugins_steer_table_is_steer_input_angle_at_random_and_stage_times(engine, rng):
    tables = [
        SteerInput.sine(0.02, 0.4),
        # Random knots (the last straight ahead) on a step that is no divisor of the stage times.
        SteerInput.from_knots("random", 0.0037, np.r_[rng.normal(0, 0.01, 40), 0.0], rng.normal(0, 0.1, 41)),
    ]
    for steer in tables:
        angle = steer_angle_function(engine.plugin_library, steer)
        times = np.concatenate(
            [
                rng.uniform(-0.1, steer.duration_s + 0.1, 3000),
                steer.step_s * np.arange(len(steer.angles_rad)),  # the knots
                0.0025 * np.arange(int(steer.duration_s / 0.0025) + 2),  # RK4 stage times at 5 ms
                [steer.duration_s, np.nextafter(steer.duration_s, 1.0), -0.0, -1e-300],
            ]
        )
        ours = np.array([angle(t) for t in times])
        # The same operations in the same order, no fused multiply-add: equal to the last bit
        # (measured 0); allowed a few eps of the amplitude for a compiler's reassociation.
        assert np.max(np.abs(ours - steer.angle(times))) <= 4 * EPS * np.max(np.abs(steer.angles_rad))


def test_the_plugin_sees_each_rk4_stage_at_its_own_time(engine, pulse):
    # mjcb_control runs after the passive stage of every evaluation: it reads the delta that this
    # evaluation's tyre forces used (the plugin state's "steer") and the time MuJoCo set.
    model = engine.lateral_model(pulse)
    model.opt.timestep = 0.01
    data = mujoco.MjData(model)
    data.qvel[0] = SPEED
    data.plugin_state[STATE_FIELDS.index("speed")] = SPEED
    seen = []
    with control_callback(lambda m, d: seen.append((d.time, d.plugin_state[STATE_FIELDS.index("steer")]))):
        for _ in range(60):
            mujoco.mj_step(model, data)
    times, deltas = np.array(seen).T
    h, stages = 0.01, np.array([0.0, 0.5, 0.5, 1.0])
    expected = (h * np.arange(60)[:, None] + h * stages[None, :]).ravel()
    # Stage times as MuJoCo sums them (t + c h, t itself a sum of steps): a few eps of 0.6 s.
    assert np.max(np.abs(times - expected)) < 1e-15
    assert np.array_equal(deltas, pulse.angle(times))
    assert np.max(deltas) == pytest.approx(0.01, rel=1e-12)  # the pulse's peak at 0.25 s, a knot


def test_steered_slip_is_alpha_minus_delta_from_the_states(steered, vehicle, engine):
    # Unit 0's wheels: velocity (V - r y, v + r x) in its frame (its origin is the mass centre,
    # u0 = V), so alpha = atan2(v + r x, V - r y), an independent truth for the plugin's output.
    names = engine.vehicle_tyres()
    delta = steered.motion.steer_angle
    v, r = steered.state("v"), steered.state("r")
    steered_axles = set(vehicle.steered_axles)
    for k, name in enumerate(names):
        unit_name, axle, side = name.split(".")
        if unit_name != vehicle.units[0].name:
            continue
        a = int(axle.removeprefix("axle"))
        x = vehicle.units[0].axles[a].x_m
        y = (1 if side == "L" else -1) * vehicle.units[0].axles[a].track_m / 2
        alpha = np.arctan2(v + r * x, SPEED - r * y)
        expected = alpha - delta if a in steered_axles else alpha
        # arctan(tan(alpha - delta)) against atan2 - delta: rounding of angles below 0.02 rad,
        # eps of which is 4e-18 (measured 3.5e-18); 25 of those.
        assert np.max(np.abs(steered.slip_angle[:, k] - expected)) < 1e-16
    assert np.max(np.abs(delta)) == pytest.approx(0.01)


def _steered_mjcf(engine, vehicle, steer):
    return vehicle_mjcf(vehicle, plugin=engine.plugin_attributes(1.0, steer=True), steer=steer)


def test_a_malformed_steer_table_is_refused_clearly(engine, vehicle, pulse, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo logs the XML's 'nan' into MUJOCO_LOG.TXT in the working folder
    good = _steered_mjcf(engine, vehicle, pulse)
    mujoco.MjModel.from_xml_string(good)  # loads
    # SteerInput built directly skips from_knots' checks: the plugin's init checks again.
    not_ending_straight = SteerInput("bad", 0.005, np.array([0.0, 0.1]), np.array([0.0, 0.0]))
    negative_step = SteerInput("bad", -0.005, np.array([0.1, 0.0]), np.array([0.0, 0.0]))
    cases = {
        _steered_mjcf(engine, vehicle, not_ending_straight): "must end straight ahead",
        _steered_mjcf(engine, vehicle, negative_step): "step h .* must be > 0 s",
        good.replace(f'name="{STEER_NUMERIC}" size=', 'name="other" size='): "names no custom <numeric>",
        good.replace(' data="0.005 ', ' data="0.005 nan ', 1).replace(
            f'size="{1 + 2 * len(pulse.angles_rad)}"', f'size="{2 + 2 * len(pulse.angles_rad)}"'
        ): "an odd size",
        good.replace(' data="0.005 0.0 ', ' data="0.005 nan ', 1): "must be finite",
        good.replace('value="1 1 0 0 0 0"', 'value="1 1 0 0 0"'): "one token per wheel",
        good.replace('value="1 1 0 0 0 0"', 'value="1 2 0 0 0 0"'): "tokens 0 or 1",
        good.replace('value="1 1 0 0 0 0"', 'value="0 0 0 0 0 0"'): "needs steered wheels",
    }
    for text, message in cases.items():
        assert text != good
        with pytest.raises(ValueError, match=f"plugin->init failed.*\\n.*combistab.tyres: .*{message}"):
            mujoco.MjModel.from_xml_string(text)
    # The engine checks a SteerInput as from_knots does before it builds a model.
    with pytest.raises(ValueError, match="must end straight ahead"):
        engine.run(SPEED, np.zeros(4), 1.0, steer=not_ending_straight)


def test_mujoco_and_native_agree_on_a_pulse_within_rk4s_error(vehicle, pulse):
    start = np.zeros(4)
    runs = {
        h: make_engine("mujoco", vehicle, step_s=h).run(SPEED, start, 10.0, steer=pulse, motion=True)
        for h in (0.01, 0.005)
    }
    native = make_engine("native", vehicle).run(SPEED, start, 10.0, steer=pulse, motion=True)
    quantities = {
        "states": lambda run: run.x,
        "positions": lambda run: run.motion.poses[:, :, :2],
        "headings": lambda run: run.motion.poses[:, :, 2],
        "cm accelerations": lambda run: run.motion.cm_lateral_acceleration,
        "axle accelerations": lambda run: run.motion.axle_lateral_acceleration,
        "slip": lambda run: run.slip_angle,
    }
    for name, of in quantities.items():
        ours, finer, theirs = of(runs[0.01]), of(runs[0.005]), of(native)
        # RK4's global error at h is C h^4 + O(h^5); Richardson's (16/15) |x_h - x_{h/2}| estimates
        # it to O(h) relative (measured within 15 % of |mujoco - native|): twice that, plus
        # native's own error (rtol 1e-10 of the quantity's scale).
        richardson = 16 / 15 * np.max(np.abs(ours - finer))
        bound = 2 * richardson + 1e-10 * np.max(np.abs(theirs))
        difference = np.max(np.abs(ours - theirs))
        assert difference < bound, name
        assert bound < 1e-7 * max(1.0, np.max(np.abs(theirs))), name  # a tight agreement all the same


def test_an_exported_steered_model_steps_as_the_engines_lateral_run(tmp_path, engine, vehicle, pulse):
    from combistab.engines._mujoco_export import export_mujoco

    start = np.array([0.0, 0.0, 0.0, 0.0])
    exported = export_mujoco(vehicle, SPEED, start, tmp_path, steer=pulse)
    # The engine's plugin is registered in this process already (the same source: the exported
    # library is its copy), so the MJCF loads without loading the copy.
    model = mujoco.MjModel.from_xml_path(str(exported.xml))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    rows = []
    for _ in range(200):
        mujoco.mj_step(model, data)
        rows.append([*data.qpos, *data.qvel])
    reference = engine.run(SPEED, start, 2.0, steer=pulse, motion=True)
    rows = np.array(rows)
    # The same model, the same steps by mj_step (rollout calls it too): bit-identical.
    assert np.array_equal(rows[:, 3], reference.x[1:, 0])
    assert np.array_equal(rows[:, 6], reference.x[1:, 2])  # r (qvel = x', y', r, dphi_1)
    assert np.array_equal(rows[:, :2], reference.motion.poses[1:, 0, :2])  # unit 0's origin = its mass centre


def test_the_steered_wheels_are_the_vehicles(vehicle, pulse):
    # Mark the tractor's rear axle steered instead of the default first one.
    tractor = vehicle.units[0]
    axles = (tractor.axles[0], dataclasses.replace(tractor.axles[1], steered=True))
    rear_steered = dataclasses.replace(
        vehicle, units=(dataclasses.replace(tractor, axles=axles), *vehicle.units[1:])
    )
    assert rear_steered.steered_axles == (1,)
    engine = make_engine("mujoco", rear_steered)
    assert engine.plugin_attributes(SPEED)["steered"] == "0 0 1 1 0 0"
    result = engine.run(SPEED, np.zeros(4), 1.0, steer=pulse)
    v, r, delta = result.state("v"), result.state("r"), result.motion.steer_angle
    for k, axle in enumerate(tractor.axles):
        for side, column in ((1, 2 * k), (-1, 2 * k + 1)):
            alpha = np.arctan2(v + r * axle.x_m, SPEED - r * side * axle.track_m / 2)
            expected = alpha - delta if k == 1 else alpha
            # As in the slip test above: rounding of angles below 0.02 rad.
            assert np.max(np.abs(result.slip_angle[:, column] - expected)) < 1e-16
    # Steering the rear axle left turns the vehicle right.
    assert result.state("r")[np.flatnonzero(np.abs(r) > 1e-9)[0]] < 0.0


def test_a_steered_run_past_the_models_range_stops_as_a_straight_one(engine):
    # A 1 rad single sine at 30 m/s: a wheel rolls backwards within 5 s (measured 4.79 s).
    steer = SteerInput.sine(1.0, 0.5)
    result = engine.run(30.0, np.zeros(4), 10.0, steer=steer, motion=True)
    assert result.status is Status.DIVERGED and "longitudinal velocity reached zero" in result.message
    n_t = len(result.t)
    assert 1 < n_t < 1001
    assert result.motion.poses.shape == (n_t, 2, 3) and np.all(np.isfinite(result.motion.poses))
    assert result.motion.axle_lateral_acceleration.shape == (n_t, 3)


def test_steered_rollouts_on_two_threads_equal_one_thread(engine, pulse):
    from combistab.engines._mujoco_rollout import initial_full_state, rollout_runs

    # The plugin keeps the table per MjData (init's copy): threads share nothing they write.
    model = engine.lateral_model(pulse)
    data = mujoco.MjData(model)
    speeds = [20.0, 22.0, 24.0, 26.0]
    cases = np.array(
        [initial_full_state(model, data, *engine.initial_qpos_qvel(v, np.zeros(4)), v) for v in speeds]
    )
    samples = 0.01 * np.arange(301)
    serial, threaded = (
        rollout_runs(model, cases, samples, 0.01, 60.0, n_angles=1, threads=threads) for threads in (1, 2)
    )
    for one, two in zip(serial, threaded, strict=True):
        assert np.array_equal(one.qpos, two.qpos) and np.array_equal(one.qvel, two.qvel)
    assert np.max(np.abs(serial[0].qvel[:, 2])) > 1e-3  # rad/s: the runs do turn
