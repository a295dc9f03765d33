"""The MuJoCo engine against independent truths: native (SciPy on the equations of derive/),
the eigenvalues of the linearised equations, and the vehicle file itself (the generated model).

MuJoCo gets only the vehicle and the tyre plug-in, so agreement with native is a cross-check of
two derivations of the same mechanics. Its own error is RK4's at h = 0.01 s; native runs at
rtol 1e-10, so every difference below is MuJoCo's step error unless a comment says otherwise.
"""

from __future__ import annotations

import re

import mujoco
import numpy as np
import pytest
from combistab.derive import derive, vehicle_parameter_vector
from combistab.engines import Status, growth_rate, make_engine, tyre_model
from combistab.engines._mujoco import MujocoEngine, _Probe, control_callback, wheel_lateral_force
from combistab.scenarios import bundled_vehicle, load_vehicle, lumped_wheels

STEP_S = 0.01
"""The engine's default RK4 step [s]."""


@pytest.fixture(scope="module")
def vehicle():
    return load_vehicle(bundled_vehicle())


@pytest.fixture(scope="module")
def a_double():
    return load_vehicle(bundled_vehicle("a_double"))


@pytest.fixture(scope="module")
def native(vehicle):
    return make_engine("native", vehicle)


@pytest.fixture(scope="module")
def engine(vehicle):
    return make_engine("mujoco", vehicle)


def divergence_time(message: str) -> float:
    match = re.match(r"diverged at t = ([0-9.]+) s: ", message)
    assert match, message
    return float(match.group(1))


def test_registry_builds_the_mujoco_engine(engine):
    assert isinstance(engine, MujocoEngine) and engine.name == "mujoco"
    assert engine.step_s == STEP_S and engine.baumgarte_per_s == 1 / STEP_S


@pytest.mark.parametrize("stem", ["tractor_semitrailer", "a_double"])
def test_generated_model_has_one_body_per_unit_and_the_vehicle_numbers(stem):
    vehicle = load_vehicle(bundled_vehicle(stem))
    engine = make_engine("mujoco", vehicle)
    model, n = engine.model, len(vehicle.units)
    # World + one body per unit; slide x, slide y, hinge psi on unit 0 and one hinge per hitch.
    assert (model.nbody, model.njnt, model.nq, model.nv) == (n + 1, n + 2, n + 2, n + 2)
    joint_names = [model.joint(j).name for j in range(model.njnt)]
    assert joint_names == ["x", "y", "psi", *(f"phi_{i}" for i in range(1, n))]
    slide, hinge = mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_HINGE
    assert list(model.jnt_type) == [slide, slide] + [hinge] * n
    # Each hinge's parent is the previous unit: a chain, not a star.
    assert [model.body(u.name).parentid[0] for u in vehicle.units] == list(range(n))
    for unit in vehicle.units:
        body = model.body(unit.name)
        # Copied from the file through repr(): exact.
        assert body.mass[0] == unit.mass_kg and body.inertia[2] == unit.yaw_inertia_kg_m2
        np.testing.assert_array_equal(body.ipos, [unit.cm_x_m, 0.0, 0.0])
    wheel_sites = [model.site(s).name for s in range(model.nsite) if ".axle" in model.site(s).name]
    assert wheel_sites == engine.vehicle_tyres()
    # The wheels, two hitch sites per hitch and the drive's site at unit 0's origin (the plugin's).
    assert model.nsite == len(lumped_wheels(vehicle)) + 2 * (n - 1) + 1


def test_a_double_model_counts():
    model = make_engine("mujoco", load_vehicle(bundled_vehicle("a_double"))).model
    # 4 units: world + 4 bodies; x, y, psi + 3 hitch hinges; 12 lumped wheels + 3 x 2 hitch sites
    # + the drive's site; one actuator, the drive.
    assert (model.nbody, model.njnt, model.nv, model.nsite, model.nu) == (5, 6, 6, 19, 1)


def test_hitches_stay_closed_and_wheels_sit_where_the_file_says(a_double, rng):
    engine = make_engine("mujoco", a_double)
    model = engine.model
    data = mujoco.MjData(model)
    wheels = lumped_wheels(a_double)
    for _ in range(5):
        data.qpos[:] = rng.uniform(-1.0, 1.0, model.nq) * [50.0, 50.0, np.pi, 1.4, 1.4, 1.4]
        mujoco.mj_kinematics(model, data)
        for front, rear in zip(a_double.units, a_double.units[1:], strict=False):
            gap = data.site(f"{front.name}.rear_hitch").xpos - data.site(f"{rear.name}.front_hitch").xpos
            # Positions ~50 m: double roundoff ~1e-14 m after a few rotations; 1e-12 leaves 100x.
            assert np.linalg.norm(gap) < 1e-12
        for wheel, name in zip(wheels, engine.vehicle_tyres(), strict=True):
            body = data.body(a_double.units[wheel.unit_index].name)
            local = body.xmat.reshape(3, 3).T @ (data.site(name).xpos - body.xpos)
            # Same roundoff argument as the hitches.
            np.testing.assert_allclose(local, [wheel.x_m, wheel.y_m, 0.0], rtol=0, atol=1e-12)


def test_float_law_is_the_plug_in(rng):
    law = tyre_model("schallamach-turner")
    for _ in range(200):
        tan_slip = float(rng.choice([-1, 1]) * 10.0 ** rng.uniform(-8, 2))
        load, stiffness, mu = rng.uniform(5e3, 1e5), rng.uniform(3e4, 8e5), rng.uniform(0.2, 1.0)
        exact = law.lateral_force(tan_slip, load, stiffness, mu)
        # The same expression with its common subexpression computed once: a few ulps apart.
        assert wheel_lateral_force(law, load, stiffness, mu)(tan_slip) == pytest.approx(
            exact, rel=1e-14, abs=0
        )


@pytest.mark.parametrize(
    ("speed", "initial"),
    [(24.0, [0.01, 0.0, 0.0, 0.0]), (24.4, [0.0, 0.0, 0.0, 0.01])],
    ids=["24.0 m/s, 0.01 rad", "24.4 m/s, 0.01 rad/s"],
)
def test_near_critical_speed_agrees_with_native_and_holds_the_speed(engine, native, speed, initial):
    result = engine.run(speed, initial, 60.0, outputs=False)
    reference = native.run(speed, initial, 60.0, outputs=False)
    assert result.status is Status.COMPLETED and result.message == "the run reached its duration"
    # RK4: one mj_forward at the step's start plus three stage evaluations per step.
    assert result.cost["steps"] == 6000 and result.cost["evaluations"] == 4 * 6000
    np.testing.assert_allclose(result.t, reference.t, rtol=0, atol=1e-12)
    # The issue's bound. Measured 3.8e-10 and 5.3e-10 rad: RK4's error at h = 0.01 on a
    # 0.01 rad oscillation (it drops ~20x at h = 0.005: fourth order).
    assert np.max(np.abs(result.state("phi_1") - reference.state("phi_1"))) < 1e-5
    assert np.max(np.abs(result.x - reference.x)) < 1e-5
    # Calibrated (issue 16), ~3x the measured (2026-12-15): phi_1 3.8e-10 and 5.3e-10 rad, all
    # states 4.3e-9 and 6.0e-9 (v, in m/s, and the rates are larger than phi_1).
    assert np.max(np.abs(result.state("phi_1") - reference.state("phi_1"))) < 1.5e-9
    assert np.max(np.abs(result.x - reference.x)) < 2e-8
    # The bound on the forward speed, after each step's projection: rounding only.
    assert result.cost["max_speed_error_mps"] < 1e-8
    # What one step drifts before it is projected away: measured 1.4e-13 m/s, the constraint
    # force being exact and the Baumgarte term holding each step's start at V (RK4's local
    # error in u0, ~h^5).
    assert result.cost["max_step_drift_mps"] < 1e-8


def test_large_disturbance_agrees_with_native_up_to_the_same_divergence(vehicle, engine, native):
    # 0.2 rad at 24 m/s lies outside the unstable limit cycle (subcritical Hopf): the motion grows
    # until a wheel rolls backwards, at 35.1 s.
    speed, initial = 24.0, [0.2, 0.0, 0.0, 0.0]
    result = engine.run(speed, initial, 60.0, outputs=False)
    reference = native.run(speed, initial, 60.0, outputs=False)
    half_step = make_engine("mujoco", vehicle, step_s=STEP_S / 2).run(speed, initial, 60.0, outputs=False)
    assert result.status is reference.status is half_step.status is Status.DIVERGED
    assert result.message.split(": ", 1)[1] == reference.message.split(": ", 1)[1]
    # MuJoCo sees the divergence at the RK4 stage that left the range: within one step.
    assert abs(divergence_time(result.message) - divergence_time(reference.message)) <= STEP_S
    n = min(len(result.t), len(reference.t), len(half_step.t))
    difference = np.max(np.abs(result.x[:n, 0] - reference.x[:n, 0]))
    # A looser bound than at 0.01 rad, because RK4's error grows with the amplitude and with the
    # tyres' nonlinearity (peak 0.76 rad, yaw rates to 2 rad/s, tyres near saturation before the
    # wheel rolls back): measured 6.0e-7 rad vs 3.8e-10 at 0.01 rad. The bound is MuJoCo's own
    # error, estimated from the half-step run (fourth order: e(h) ~ 16/15 |y_h - y_{h/2}|,
    # measured 5.9e-7), with a factor 1.5 for the estimate's own uncertainty, plus 5e-8 for
    # native's error (measured 1.2e-8 against a run at rtol 1e-13): the difference must be
    # MuJoCo's step error and nothing else. It is also under the 1e-5.
    own_error = 16 / 15 * np.max(np.abs(result.x[:n, 0] - half_step.x[:n, 0]))
    assert difference <= 1.5 * own_error + 5e-8
    assert difference < 1e-5
    # The forward speed holds even here, where one step drifts by up to ~1e-7 m/s before the
    # projection removes it.
    assert result.cost["max_speed_error_mps"] < 1e-8


def test_growth_rates_equal_the_critical_eigenvalue(engine, vehicle):
    derivation = derive(vehicle, order=3)
    p = vehicle_parameter_vector(derivation, vehicle)
    for speed in (22.0, 24.0, 26.0):
        rate = growth_rate(engine.run(speed, [0.0, 0.0, 0.0, 1e-4], 60.0, outputs=False))
        eigenvalues = np.linalg.eigvals(derivation.truncated.linear(speed, p))
        critical = max(eigenvalues, key=lambda lam: lam.real if lam.imag > 0 else -np.inf)
        # The 1e-4 1/s (measured within 6e-7): peaks after 10 s, when the faster modes
        # (Re < -2.3 1/s) have decayed by e^-23; the nonlinear share at 1e-4 rad/s is ~1e-8.
        assert rate.sigma_per_s == pytest.approx(critical.real, abs=1e-4)
        # Calibrated (issue 16): 5x the largest measured, +5.7e-7 1/s at 26 m/s (as native's: the
        # peak fit's own error; +4.9e-10 and +6.2e-9 at 22 and 24 m/s).
        assert rate.sigma_per_s == pytest.approx(critical.real, abs=3e-6)


def assert_same_outputs(engine, speed, reference):
    """MuJoCo's outputs (contract item 4) at ``reference``'s states equal ``reference``'s.

    The same states and the same tyre law, with kinematics and drive force through different
    paths (MuJoCo's body velocities and M^-1 vs derive/'s generated expressions and Kane's
    momentum balance), so only roundoff separates them.
    """
    slip, force, drive = engine._outputs(speed, reference.x)
    scale = np.max(np.abs(reference.tyre_force))
    # Slip angles below ~0.5 rad: roundoff ~1e-16 rad (measured <= 3e-16).
    np.testing.assert_allclose(slip, reference.slip_angle, rtol=0, atol=1e-14)
    # Forces to ~1e5 N: measured <= 9e-16 of the largest tyre force.
    np.testing.assert_allclose(force, reference.tyre_force, rtol=0, atol=1e-13 * scale)
    # The drive force sums inertial terms as large as the tyre forces: measured <= 2e-14 of them.
    np.testing.assert_allclose(drive, reference.drive_force, rtol=0, atol=1e-12 * scale)


def test_outputs_equal_natives_at_the_same_states(engine, native, rng):
    for _ in range(10):
        speed = rng.uniform(10.0, 30.0)
        initial = rng.normal(size=4) * [0.2, 0.5, 0.2, 0.3]
        assert_same_outputs(engine, speed, native.run(speed, initial, 0.5, sample_step=0.05))


def test_outputs_along_a_run_follow_natives(engine, native):
    mine = engine.run(22.0, [0.05, 0.0, 0.0, 0.0], 5.0, sample_step=0.1)
    theirs = native.run(22.0, [0.05, 0.0, 0.0, 0.0], 5.0, sample_step=0.1)
    assert mine.tyre_force.shape == (51, 6) == mine.slip_angle.shape and mine.drive_force.shape == (51,)
    # Outputs at t = 0 come from the same state: roundoff only.
    assert_same_outputs(engine, 22.0, theirs)
    # Along the runs the states differ by RK4's error (measured 5e-9 of the peak), and the
    # outputs are smooth in them (measured 2e-9 to 3e-9 of each output's peak): 1e-7 leaves ~30x.
    for ours, reference in [
        (mine.slip_angle, theirs.slip_angle),
        (mine.tyre_force, theirs.tyre_force),
        (mine.drive_force, theirs.drive_force),
    ]:
        assert np.max(np.abs(ours - reference)) <= 1e-7 * np.max(np.abs(reference))


def test_jackknife_diverges_with_its_time(engine, native):
    # At 10 m/s an articulation rate of -2 rad/s from 1 rad folds the trailer past 90 degrees.
    initial = [1.0, 0.0, 0.0, -2.0]
    result, reference = engine.run(10.0, initial, 10.0), native.run(10.0, initial, 10.0)
    assert result.status is Status.DIVERGED
    assert result.message.endswith("an articulation angle reached 90 degrees (jackknife)")
    # Checked after every step: within one step of native's event time (0.9668 s).
    assert abs(divergence_time(result.message) - divergence_time(reference.message)) <= STEP_S
    assert result.t[-1] < divergence_time(result.message) and len(result.t) == len(result.x)
    assert np.all(np.abs(result.state("phi_1")) < np.pi / 2)
    assert mujoco.get_mjcb_control() is None


def test_wheel_rolling_backwards_diverges_without_exception(engine, native):
    result = engine.run(35.0, [0.0, 0.0, 0.0, 0.1], 60.0)
    reference = native.run(35.0, [0.0, 0.0, 0.0, 0.1], 60.0, outputs=False)
    assert result.status is Status.DIVERGED
    assert result.message.endswith(
        "a wheel's longitudinal velocity reached zero (slip angle past 90 degrees)"
    )
    # MuJoCo reports the time of the RK4 stage that left the range: within one step of native's.
    assert abs(divergence_time(result.message) - divergence_time(reference.message)) <= STEP_S
    assert np.all(np.isfinite(result.tyre_force)) and result.t[-1] < 60.0


def test_an_initial_state_outside_the_range_diverges_at_once(engine):
    # At 3 m/s, 1.5 rad and 0.5 rad/s the trailer's left wheel rolls backwards already at t = 0
    # (u1 = 3 cos 1.5 = 0.21 m/s < 0.5 rad/s x 1.2 m); native's events, which need a sign
    # change, do not see it.
    result = engine.run(3.0, [1.5, 0.0, 0.0, 0.5], 1.0)
    assert result.status is Status.DIVERGED and result.cost["steps"] == 1
    assert result.message == (
        "diverged at t = 0.0000 s: a wheel's longitudinal velocity reached zero (slip angle past 90 degrees)"
    )
    folded = engine.run(3.0, [-1.6, 0.0, 0.0, 0.0], 1.0)
    assert folded.status is Status.DIVERGED and len(folded.t) == 1
    assert folded.message == "diverged at t = 0.0000 s: an articulation angle reached 90 degrees (jackknife)"


@pytest.mark.parametrize(("forces", "steps"), [("plugin", 0), ("compiled", 1)])
def test_budget_ends_the_run_with_timeout(vehicle, forces, steps):
    # The callback engine checks the clock after every step, the plugin's before every chunk of
    # steps (mujoco.rollout): a spent budget stops either before it has a second sample.
    engine = make_engine("mujoco", vehicle, forces=forces)
    result = engine.run(20.0, [0.0, 0.0, 0.0, 0.01], 60.0, budget_s=1e-9)
    assert result.status is Status.TIMEOUT and "budget" in result.message
    assert result.cost["steps"] == steps and len(result.t) == 1
    assert mujoco.get_mjcb_control() is None


def test_callback_is_installed_only_during_a_run_and_always_reset(vehicle, monkeypatch):
    engine = make_engine("mujoco", vehicle, forces="compiled")
    seen = []
    original = engine._control

    def spy(data, probe):
        callback = original(data, probe)

        def wrapped(m, d):
            seen.append(mujoco.get_mjcb_control() is wrapped)
            callback(m, d)

        return wrapped

    monkeypatch.setattr(engine, "_control", spy)
    assert mujoco.get_mjcb_control() is None
    engine.run(20.0, [0.01, 0.0, 0.0, 0.0], 0.05)
    assert seen and all(seen) and mujoco.get_mjcb_control() is None

    # A bug inside the callback (here: tyre forces that raise) is re-raised after MuJoCo
    # returns, and the callback is reset all the same: in the compiled forces' wrapper and in a
    # tyre law of the Python twin.
    def broken_forces(data, probe, rhs):
        def forces():
            raise RuntimeError("broken tyre forces")

        return forces

    monkeypatch.setattr(engine, "_compiled_tyre_forces", broken_forces)
    with pytest.raises(RuntimeError, match="broken tyre forces"):
        engine.run(20.0, [0.01, 0.0, 0.0, 0.0], 1.0)
    assert mujoco.get_mjcb_control() is None

    def broken_law(*arguments):
        raise RuntimeError("broken tyre law")

    twin = make_engine("mujoco", vehicle, forces="python")
    monkeypatch.setattr(twin, "_wheels", [w[:4] + (broken_law,) + w[5:] for w in twin._wheels])
    with pytest.raises(RuntimeError, match="broken tyre law"):
        twin.run(20.0, [0.01, 0.0, 0.0, 0.0], 1.0)
    assert mujoco.get_mjcb_control() is None


def test_a_previous_callback_is_restored():
    def other(m, d):
        pass

    try:
        mujoco.set_mjcb_control(other)
        with control_callback(None):
            assert mujoco.get_mjcb_control() is None
        assert mujoco.get_mjcb_control() is other
    finally:
        mujoco.set_mjcb_control(None)


@pytest.mark.parametrize("forces", ["plugin", "compiled"])
def test_runs_in_threads_take_turns_and_equal_serial_runs(vehicle, forces):
    # Callback engines take turns (one mjcb_control per process); the plugin's runs go at once.
    from concurrent.futures import ThreadPoolExecutor

    engine = make_engine("mujoco", vehicle, forces=forces)
    initials = [[0.01 * k, 0.0, 0.0, 0.0] for k in range(1, 5)]
    serial = [engine.run(22.0, y0, 3.0).x for y0 in initials]
    with ThreadPoolExecutor(max_workers=4) as pool:
        threaded = list(pool.map(lambda y0: engine.run(22.0, y0, 3.0).x, initials))
    # Same engine, same arithmetic: bit for bit, unless a run saw another's callback or data.
    for a, b in zip(serial, threaded, strict=True):
        np.testing.assert_array_equal(a, b)
    assert mujoco.get_mjcb_control() is None


def test_a_sample_step_that_is_not_a_multiple_of_the_step(engine, native):
    # 0.025 s samples: each interval is split into ceil(2.5) = 3 steps of 1/120 s.
    result = engine.run(22.0, [0.02, 0.0, 0.0, 0.0], 5.0, sample_step=0.025, outputs=False)
    reference = native.run(22.0, [0.02, 0.0, 0.0, 0.0], 5.0, sample_step=0.025, outputs=False)
    assert result.cost["steps"] == 3 * 200 and len(result.t) == 201
    # A smaller step than 0.01 s over 5 s at 0.02 rad: RK4's error ~1e-10 rad; 1e-8 leaves 100x.
    assert np.max(np.abs(result.x - reference.x)) < 1e-8
    # Calibrated (issue 16): 3x the measured 3.3e-10.
    assert np.max(np.abs(result.x - reference.x)) < 1e-9


def test_bad_options_are_named(vehicle):
    with pytest.raises(ValueError, match=r"step_s must be a finite number > 0 s, got 0\.0"):
        make_engine("mujoco", vehicle, step_s=0.0)
    with pytest.raises(
        ValueError, match=r"baumgarte_per_s must be in \[0, 2 / step_s\) = \[0, 200\), got 300"
    ):
        make_engine("mujoco", vehicle, baumgarte_per_s=300)


def test_a_double_runs_and_agrees_with_native(a_double):
    engine, native = make_engine("mujoco", a_double), make_engine("native", a_double)
    initial = [0.01, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    # 25 m/s is just below the A-double's predicted critical speed (25.8 m/s).
    result = engine.run(25.0, initial, 20.0)
    reference = native.run(25.0, initial, 20.0)
    assert result.status is Status.COMPLETED and result.states == reference.states
    # The 1e-5 on every articulation angle; measured 2e-10 to 5e-10 rad.
    assert np.max(np.abs(result.x[:, :3] - reference.x[:, :3])) < 1e-5
    # Calibrated (issue 16): 3x the measured 4.6e-10 rad (2026-12-15).
    assert np.max(np.abs(result.x[:, :3] - reference.x[:, :3])) < 1.5e-9
    assert result.cost["max_speed_error_mps"] < 1e-8  # the bound, measured 1e-12
    assert_same_outputs(engine, 25.0, reference)


@pytest.mark.slow
@pytest.mark.parametrize("speed_factor", [0.97, 1.03])
def test_eight_unit_chain_agrees_with_the_independent_model(kicked_eight_unit_runs, speed_factor):
    # 3 % below and above V_c, against the independent Newton-Euler equations (conftest).
    result, half, reference = kicked_eight_unit_runs("mujoco", speed_factor, step_s=STEP_S / 2)
    difference = np.max(np.abs(result.x - reference))
    # RK4's error at h = 0.01 s: measured 8.6e-8 of max |y| (0.14 to 0.23, the articulation
    # rates of the rear units) at both speeds; 1e-6 leaves 12x that and is still 300x below
    # Exudyn's step error on the same runs.
    assert difference < 1e-6 * np.max(np.abs(reference))
    # Calibrated: the difference is RK4's own step error, 16/15 |y_h - y_h/2| (fourth order),
    # and nothing else: measured ratio 0.9998 at both speeds (the reference's error is ~1e-3 of
    # it); 5 % leaves 250x that.
    assert difference <= 1.05 * 16 / 15 * np.max(np.abs(result.x - half.x))


@pytest.mark.parametrize("stem", ["tractor_semitrailer", "a_double"])
def test_compiled_tyre_forces_equal_their_python_twin(stem, rng):
    # The default compiled kernel and the Python callback at large random states (|phi_i| <= 0.5
    # rad, |v| <= 1 m/s, |r|, |dphi_i| <= 0.5 rad/s at 10..35 m/s, as in test_independent_model):
    # MuJoCo's accelerations with each installed, and the tyre and drive-force outputs.
    vehicle = load_vehicle(bundled_vehicle(stem))
    compiled = make_engine("mujoco", vehicle, forces="compiled")
    twin = make_engine("mujoco", vehicle, forces="python")
    n = len(vehicle.units)
    for _ in range(20):
        state = np.concatenate(
            [rng.uniform(-0.5, 0.5, n - 1), rng.uniform(-1.0, 1.0, 1), rng.uniform(-0.5, 0.5, n)]
        )
        speed = rng.uniform(10.0, 35.0)
        results = []
        for engine in (compiled, twin):
            data = mujoco.MjData(engine.model)
            probe = _Probe(len(engine.vehicle_tyres()))
            with control_callback(engine._control(data, probe)):
                engine._set_state(data, speed, state)
                mujoco.mj_forward(engine.model, data)
            assert probe.error is None and probe.trouble is None
            results.append(np.concatenate([data.qacc, probe.tan_slip, probe.tyre_force, [probe.drive_force]]))
        # The same sums in another order (C against Python floats, gcc -O2 without fast-math):
        # rounding, measured <= 3.8e-14 of each quantity's scale (qacc: differences of tyre forces
        # of 1e5 N); 1e-12 leaves 25x that. tests/mutation.py's M1-M3 (a factor 1.001 in the
        # Python twin's slip, moment arm, wheel velocity) fail it.
        scale = np.maximum(np.abs(results[1]), 1.0)
        assert np.max(np.abs(results[0] - results[1]) / scale) < 1e-12
