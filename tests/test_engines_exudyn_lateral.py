"""The Exudyn engine's lateral runs: steer input and motion, against its own states, the vehicle's
geometry, the integrator's known relation between its accelerations and velocities, and native.

Exudyn's GeneralizedAlpha (spectral radius rho = 0.8, step h = 5 ms) is second order. Between
steps its solution is the sample of a smooth motion whose velocity differs from the derivative of
the coordinates by C_Q h^2 v'', and whose acceleration differs from the derivative of the
velocities by C_V h^2 a'' (from the integrator's update formulas with Chung and Hulbert's
parameters, see ``_velocity_constant``; measured 0.0895 h^2 a'' to four digits). The bounds below
are those terms plus the error of the difference formula, not fitted to the output.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from combistab.engines import Status, make_engine, tyre_model
from combistab.scenarios import SteerInput, bundled_vehicle, load_vehicle, lumped_wheels

SPEED = 24.0
PULSE = SteerInput.pulse(0.01, 0.5)
"""A 0.01 rad half-sine pulse of 0.5 s: delta > 0 (to the left) during (0, 0.5 s), zero after."""

DIFFERENCE_8 = np.array([1 / 280, -4 / 105, 1 / 5, -4 / 5, 0.0, 4 / 5, -1 / 5, 4 / 105, -1 / 280])
DIFFERENCE_6 = np.array([-1 / 60, 3 / 20, -3 / 4, 0.0, 3 / 4, -3 / 20, 1 / 60])
"""Central first-derivative stencils of order 8 and 6 (their difference estimates the 6th's
truncation error, which bounds the 8th's)."""

HALF_WIDTH = 4
"""Samples on each side of the 8th-order stencil; results are compared on samples 4..n-5."""


def _position_constant(rho: float) -> float:
    """C_Q: GeneralizedAlpha's smooth coordinates q have q' = v + C_Q h^2 v'' (1/12 at rho = 1, the
    trapezoidal rule's), from q_{n+1} = q_n + h v_n + h^2 ((1/2 - beta) a*_n + beta a*_{n+1})
    with Chung and Hulbert's alpha_m = (2 rho - 1) / (rho + 1), alpha_f = rho / (rho + 1),
    beta = (1 - alpha_m + alpha_f)^2 / 4 and the algorithmic accelerations a*."""
    return (rho**2 - rho + 1) / (3 * (1 + rho) ** 2)


def _velocity_constant(rho: float) -> float:
    """C_V: the smooth velocities v have v' = a + C_V h^2 a'' (a the accelerations that satisfy
    the equations of motion), from v_{n+1} = v_n + h ((1 - gamma) a*_n + gamma a*_{n+1}),
    gamma = 1/2 - alpha_m + alpha_f, and (1 - alpha_m) a*_{n+1} + alpha_m a*_n = (1 - alpha_f)
    a_{n+1} + alpha_f a_n, expanded for a = exp(lambda t) to order (lambda h)^2."""
    return (7 * rho**2 - 10 * rho + 7) / (12 * (1 + rho) ** 2)


def differentiate(y: np.ndarray, step: float, stencil: np.ndarray = DIFFERENCE_8) -> np.ndarray:
    """dy/dt on samples HALF_WIDTH..n-1-HALF_WIDTH of y (n_t, ...) by a central stencil."""
    k = len(stencil) // 2
    n = len(y)
    out = sum(w * y[j : n - 2 * k + j] for j, w in enumerate(stencil)) / step
    trim = HALF_WIDTH - k
    return out[trim : len(out) - trim] if trim else out


def second_difference(y: np.ndarray, step: float) -> np.ndarray:
    """y'' on samples HALF_WIDTH..n-1-HALF_WIDTH by the 3-point difference."""
    out = (y[2:] - 2 * y[1:-1] + y[:-2]) / step**2
    return out[HALF_WIDTH - 1 : len(out) - HALF_WIDTH + 1]


def away_from_kinks(t: np.ndarray, step: float, kinks) -> np.ndarray:
    """Mask of t (trimmed) whose stencils (8th order and the 3-point one on top) do not reach over a
    kink of the motion (where delta' jumps, a_y'' does not exist)."""
    return np.all([np.abs(t - kink) > (HALF_WIDTH + 1) * step + 1e-9 for kink in kinks], axis=0)


def towing_wheel_slip(vehicle, wheel, speed, states) -> np.ndarray:
    """alpha [rad] (n_t,) of a wheel of unit 0 from the common states (v, r), the forward speed
    (u = V: the speed constraint holds to 1e-8 m/s) and the file's geometry."""
    n = len(vehicle.units)
    a, b = wheel.x_m - vehicle.units[0].cm_x_m, wheel.y_m
    return np.arctan((states[:, n - 1] + a * states[:, n]) / (speed - b * states[:, n]))


def point_velocities(vehicle, speed, states, poses, lever_arms):
    """Road-frame velocities (n_t, 2) of points on each unit's x axis, ``lever_arms`` [unit] the
    points' distances ahead of the unit's mass centre, from the common states (v, r, dphi), the
    forward speed and the poses' headings through the hitches (not from Exudyn's velocities)."""
    units = vehicle.units
    n = len(units)
    psi = poses[:, :, 2]
    v, rates = states[:, n - 1 : n], states[:, n : n + 1].repeat(n, axis=1)
    rates[:, 1:] += np.cumsum(states[:, n + 1 :], axis=1)
    along = np.stack([np.cos(psi), np.sin(psi)], axis=-1)
    normal = np.stack([-np.sin(psi), np.cos(psi)], axis=-1)
    cm_velocity = [speed * along[:, 0] + v * normal[:, 0]]
    for i in range(1, n):
        front_arm = units[i - 1].rear_hitch_x_m - units[i - 1].cm_x_m
        hitch = cm_velocity[i - 1] + (rates[:, i - 1] * front_arm)[:, None] * normal[:, i - 1]
        cm_velocity.append(hitch + (rates[:, i] * units[i].cm_x_m)[:, None] * normal[:, i])
    return {
        (i, arm): cm_velocity[i] + (rates[:, i] * arm)[:, None] * normal[:, i]
        for i, arms in enumerate(lever_arms)
        for arm in arms
    }


@pytest.fixture(scope="module")
def vehicle():
    return load_vehicle(bundled_vehicle("tractor_semitrailer"))


@pytest.fixture(scope="module")
def exudyn(vehicle):
    return make_engine("exudyn", vehicle)


@pytest.fixture(scope="module")
def pulse_run(exudyn):
    """10 s with the pulse from straight running at 24 m/s (0.3 s of wall time)."""
    result = exudyn.run(SPEED, np.zeros(4), 10.0, steer=PULSE)
    assert result.status is Status.COMPLETED
    return result


def test_a_straight_lateral_run_is_the_plain_run_with_its_motion(exudyn, vehicle):
    initial = [0.01, 0.0, 0.0, 0.0]
    plain = exudyn.run(SPEED, initial, 3.0)
    lateral = exudyn.run(SPEED, initial, 3.0, motion=True)
    assert plain.motion is None and lateral.status is Status.COMPLETED
    # The same computation: equal to the last bit.
    for name in ("t", "x", "slip_angle", "tyre_force", "drive_force"):
        assert np.array_equal(getattr(lateral, name), getattr(plain, name)), name
    motion, n_t = lateral.motion, len(plain.t)
    assert motion.poses.shape == (n_t, 2, 3)
    assert motion.cm_lateral_acceleration.shape == (n_t, 2)
    assert motion.axle_lateral_acceleration.shape == (n_t, len(exudyn.vehicle_axles())) == (n_t, 3)
    assert motion.steer_angle.shape == (n_t,) and not motion.steer_angle.any()
    # Unit 0's mass centre starts at the origin heading along X; unit 1's where phi_1 puts it.
    assert motion.poses[0, 0].tolist() == [0.0, 0.0, 0.0] and motion.poses[0, 1, 2] == 0.01
    assert not motion.poses.flags.writeable


def test_poses_agree_with_the_states_and_close_the_hitch(pulse_run, vehicle):
    poses, step = pulse_run.motion.poses, pulse_run.t[1] - pulse_run.t[0]
    # The states are differences of the same recorded headings: equal to the last bit (a check
    # that poses and states are the same rows).
    assert np.array_equal(poses[:, 1, 2] - poses[:, 0, 2], pulse_run.state("phi_1"))
    # d psi_0 / dt by the 8th-order difference against r: they differ by GeneralizedAlpha's
    # C_Q h^2 r'' (at most 1.2e-6 rad/s here, against r up to 0.024 rad/s; one sample of shift
    # would be 5e-4) plus the difference's truncation (bounded by the 6th-order one's, 7e-12);
    # 5 % over the first covers its next-order terms. Measured 1.22e-6 against a bound of 1.28e-6.
    r = pulse_run.state("r")
    t = pulse_run.t[HALF_WIDTH:-HALF_WIDTH]
    smooth = away_from_kinks(t, step, [PULSE.duration_s])
    rate = differentiate(poses[:, 0, 2], step)
    truncation = np.max(np.abs(rate - differentiate(poses[:, 0, 2], step, DIFFERENCE_6))[smooth])
    integrator = _position_constant(0.8) * pulse_run.cost["step_s"] ** 2 * second_difference(r, step)
    assert (
        np.max(np.abs(rate - r[HALF_WIDTH:-HALF_WIDTH])[smooth])
        < 1.05 * np.max(np.abs(integrator[smooth])) + truncation
    )
    # The hitch points from the poses and the vehicle file coincide: the joint is position-level
    # (index 3), so their gap is round-off of ~240 m coordinates (~1e-13 m) and Newton's
    # tolerance; 1e-9 m moves a wheel's slip by ~1e-10 rad. Measured 6e-14 m.
    front, rear = vehicle.units
    hitch_on = [
        poses[:, i, :2] + x * np.column_stack([np.cos(poses[:, i, 2]), np.sin(poses[:, i, 2])])
        for i, x in ((0, front.rear_hitch_x_m - front.cm_x_m), (1, -rear.cm_x_m))
    ]
    assert np.max(np.linalg.norm(hitch_on[0] - hitch_on[1], axis=1)) < 1e-9


def test_lateral_accelerations_agree_with_differenced_velocities(pulse_run, vehicle):
    motion, step = pulse_run.motion, pulse_run.t[1] - pulse_run.t[0]
    units = vehicle.units
    arms = [[0.0, *(axle.x_m - unit.cm_x_m for axle in unit.axles)] for unit in units]
    velocities = point_velocities(vehicle, SPEED, pulse_run.x, motion.poses, arms)
    psi = motion.poses[HALF_WIDTH:-HALF_WIDTH, :, 2]
    t = pulse_run.t[HALF_WIDTH:-HALF_WIDTH]
    smooth = away_from_kinks(t, step, [PULSE.duration_s])
    h2 = pulse_run.cost["step_s"] ** 2
    axle = 0
    for i, unit_arms in enumerate(arms):
        for arm in unit_arms:
            if arm == 0.0:
                exudyn_a = motion.cm_lateral_acceleration[:, i]
            else:
                exudyn_a, axle = motion.axle_lateral_acceleration[:, axle], axle + 1
            # The point's acceleration along its unit's y axis, from differenced velocities.
            normal = np.column_stack([-np.sin(psi[:, i]), np.cos(psi[:, i])])
            differenced = np.sum(normal * differentiate(velocities[i, arm], step), axis=1)
            sixth = np.sum(normal * differentiate(velocities[i, arm], step, DIFFERENCE_6), axis=1)
            # They differ by GeneralizedAlpha's C_V h^2 a'' (1.9e-5 m/s^2 at most, at the
            # tractor during the pulse, against a_y up to 0.33 m/s^2) plus the difference's
            # truncation and noise (bounded by the 6th-order one's, 2e-8 m/s^2; the velocities
            # carry Newton's ~1e-10 m/s); 5 % over the first covers its next-order terms (the
            # (lambda h)^3 coefficient is 1e-3). Measured ratio to C_V h^2 max|a''|: 1.0003.
            integrator = _velocity_constant(0.8) * h2 * second_difference(exudyn_a, step)
            error = np.abs(differenced - exudyn_a[HALF_WIDTH:-HALF_WIDTH])[smooth]
            bound = 1.05 * np.max(np.abs(integrator[smooth])) + np.max(np.abs(differenced - sixth)[smooth])
            assert np.max(error) < bound, (i, arm)
    assert axle == motion.axle_lateral_acceleration.shape[1]


def test_a_left_pulse_yaws_left_and_leaves_the_engine_straight(exudyn, vehicle, pulse_run):
    r = pulse_run.state("r")
    # delta > 0 turns the front wheels to the left: the yaw rate's first clear move is positive.
    first = np.argmax(np.abs(r) > 1e-3 * np.max(np.abs(r)))
    assert r[first] > 0 and pulse_run.t[first] < PULSE.duration_s
    assert np.array_equal(pulse_run.motion.steer_angle, PULSE.angle(pulse_run.t))
    # After a steered run stopped mid-manoeuvre (delta = 0.02 rad at its end, 0.25 s into a
    # 1 Hz sine), the same engine runs straight: the same numbers as a freshly built engine's,
    # to the last bit.
    exudyn.run(SPEED, np.zeros(4), 0.25, steer=SteerInput.sine(0.02, 1.0))
    after = exudyn.run(SPEED, [0.01, 0.0, 0.0, 0.0], 2.0)
    fresh = make_engine("exudyn", vehicle).run(SPEED, [0.01, 0.0, 0.0, 0.0], 2.0)
    for name in ("x", "slip_angle", "tyre_force", "drive_force"):
        assert np.array_equal(getattr(after, name), getattr(fresh, name)), name


def test_steered_wheels_slip_by_alpha_minus_delta(pulse_run, vehicle):
    wheels = lumped_wheels(vehicle)
    states, delta = pulse_run.x, PULSE.angle(pulse_run.t)
    steering = (pulse_run.t > 0.0) & (pulse_run.t < PULSE.duration_s)
    for j, w in enumerate(wheels):
        if w.unit_index != 0:
            continue  # the trailer's wheels: unsteered, the code of straight runs
        alpha = towing_wheel_slip(vehicle, w, SPEED, states)
        steered = w.axle_index in vehicle.steered_axles
        expected = alpha - delta if steered else alpha
        # Both from the same recorded motion: the speed constraint's error (< 1e-8 m/s over
        # 24 m/s) and round-off; 1e-9 rad against a delta of up to 0.01 rad. Measured 1.3e-15.
        # (Without the steer, the steered wheels' slip would be off by delta itself.)
        np.testing.assert_allclose(pulse_run.slip_angle[:, j], expected, rtol=0, atol=1e-9)
        if steered:
            # The steer shows in the slip: by delta, up to 0.01 rad, at the samples inside the pulse.
            assert np.max(np.abs(pulse_run.slip_angle[steering, j] - alpha[steering])) > 0.009
        force = tyre_model(w.tyre_model).lateral_force(
            np.tan(pulse_run.slip_angle[:, j]), w.load_N, w.cornering_stiffness_N_per_rad, w.mu
        )
        # The force of that slip, by the plug-in: round-off of the tan/arctan pair (measured 0).
        np.testing.assert_allclose(pulse_run.tyre_force[:, j], force, rtol=1e-12, atol=1e-9)


def test_symbolic_and_python_steer_agree(vehicle):
    # The symbolic function reads delta from the knot interval's cubic that the pre-step
    # function sets; the Python one evaluates steer.angle(t) itself: two implementations.
    steer = SteerInput.sine(0.02, 1.0)
    fast = make_engine("exudyn", vehicle).run(SPEED, np.zeros(4), 2.0, steer=steer)
    twin = make_engine("exudyn", vehicle, tyre_function="python").run(SPEED, np.zeros(4), 2.0, steer=steer)
    # Round-off differences (C++ against Python, Horner against the Hermite basis: ~1e-17 rad)
    # pass through Newton (relative tolerance 1e-10), as in the unsteered comparison; measured
    # 3e-12 against states of ~0.05.
    np.testing.assert_allclose(fast.x, twin.x, rtol=0, atol=1e-9)
    assert np.max(np.abs(fast.x[:, 2])) > 0.01  # the steer did move the vehicle


def test_bad_steer_is_named(exudyn):
    with pytest.raises(TypeError, match="steer must be a SteerInput or None, got float"):
        exudyn.run(SPEED, np.zeros(4), 1.0, steer=0.01)


@pytest.fixture(scope="module")
def native(vehicle):
    return make_engine("native", vehicle)


def test_pulse_response_agrees_with_native(exudyn, vehicle, native, pulse_run):
    reference = native.run(SPEED, np.zeros(4), 10.0, steer=PULSE)
    half_step = make_engine("exudyn", vehicle, step_s=2.5e-3).run(SPEED, np.zeros(4), 10.0, steer=PULSE)
    assert reference.status is Status.COMPLETED and np.array_equal(reference.t, pulse_run.t)
    assert np.array_equal(reference.motion.steer_angle, pulse_run.motion.steer_angle)
    motion, motion_reference, motion_half = pulse_run.motion, reference.motion, half_step.motion

    def quantities(result, motion):
        poses = motion.poses
        return {
            "states": result.x,
            # X and Y against the lateral excursion: both are errors of the same path.
            "positions": poses[:, :, :2].reshape(len(poses), -1),
            "headings": poses[:, :, 2],
            "cm_acceleration": motion.cm_lateral_acceleration,
            "axle_acceleration": motion.axle_lateral_acceleration,
        }

    ours, theirs, halved = (
        quantities(r, m)
        for r, m in ((pulse_run, motion), (reference, motion_reference), (half_step, motion_half))
    )
    lateral_excursion = np.max(np.abs(motion_reference.poses[:, :, 1]))
    for name, value in ours.items():
        difference = np.max(np.abs(value - theirs[name]), axis=0)
        amplitude = lateral_excursion if name == "positions" else np.max(np.abs(theirs[name]), axis=0)
        # GeneralizedAlpha's error is second order in h (module docstring of the engine, 5): the
        # free critical mode's phase error, 4e-4 of the amplitude per 60 s at h = 5 ms, is 7e-5
        # after 10 s, and the forced pulse (pi / 0.5 s = 6.3 rad/s) adds C_V (6.3 h)^2 = 9e-5;
        # 1e-3 of each amplitude leaves 5x. Measured 8e-5 to 1.3e-4 (1e-6 of X's 240 m).
        assert np.all(difference < 1e-3 * amplitude), name
        # Calibrated (as tests/test_engines_exudyn.py's STEP_ERROR_FACTOR): the difference is
        # Exudyn's own step error, 4/3 |y_h - y_{h/2}|, and nothing else; measured ratio
        # 0.9998 to 1.0003.
        own_error = 4 / 3 * np.max(np.abs(value - halved[name]), axis=0)
        assert np.all(difference <= 1.05 * own_error), name


def test_every_steered_axle_turns(vehicle, native):
    # Both tractor axles marked steered (as a file's `steered = true` would): all four of its
    # wheels slip by alpha - delta, which native's derived equations take from the same flag.
    tractor = vehicle.units[0]
    axles = tuple(dataclasses.replace(a, steered=True) for a in tractor.axles)
    both = dataclasses.replace(vehicle, units=(dataclasses.replace(tractor, axles=axles), *vehicle.units[1:]))
    assert both.steered_axles == (0, 1)
    result = make_engine("exudyn", both).run(20.0, np.zeros(4), 5.0, steer=PULSE)
    reference = make_engine("native", both).run(20.0, np.zeros(4), 5.0, steer=PULSE)
    single = native.run(20.0, np.zeros(4), 5.0, steer=PULSE)
    # As in the comparison above: 1e-3 of each state's amplitude covers Exudyn's step error
    # (measured 7.5e-5); the response differs from the front-steered one by far more (the
    # rear axle's steer cancels most of the yaw: r peaks at 0.0034 against 0.023 rad/s).
    amplitude = np.max(np.abs(reference.x), axis=0)
    assert np.all(np.max(np.abs(result.x - reference.x), axis=0) < 1e-3 * amplitude)
    assert np.max(np.abs(single.x[:, 2])) > 2 * np.max(np.abs(reference.x[:, 2]))
    delta = PULSE.angle(result.t)
    for j, w in enumerate(lumped_wheels(both)[:4]):
        # As in test_steered_wheels_slip_by_alpha_minus_delta (measured 1e-15 rad).
        expected = towing_wheel_slip(both, w, 20.0, result.x) - delta
        np.testing.assert_allclose(result.slip_angle[:, j], expected, rtol=0, atol=1e-9)


def test_a_steered_run_that_diverges_stops_at_natives_time(exudyn, native):
    # Above the critical speed a 0.05 rad pulse grows into a runaway (until a wheel rolls back).
    steer = SteerInput.pulse(0.05, 0.5)
    result = exudyn.run(35.0, np.zeros(4), 30.0, steer=steer)
    reference = native.run(35.0, np.zeros(4), 30.0, steer=steer)
    assert result.status is Status.DIVERGED and reference.status is Status.DIVERGED
    stop, stop_reference = (
        float(r.message.removeprefix("diverged at t = ").split(" s")[0]) for r in (result, reference)
    )
    # As for the unsteered jackknife (tests/test_engines_exudyn.py): Exudyn notices at the end of
    # a 5 ms step, native at the event's root, on trajectories ~1e-3 of the amplitude apart;
    # 20 ms covers both. Measured 3 ms.
    assert abs(stop - stop_reference) < 0.02
    motion, n_t = result.motion, len(result.t)
    assert result.t[-1] <= stop and motion.poses.shape == (n_t, 2, 3)
    assert motion.axle_lateral_acceleration.shape == (n_t, 3) and motion.steer_angle.shape == (n_t,)
