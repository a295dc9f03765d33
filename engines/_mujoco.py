"""The MuJoCo engine: the vehicle as a MuJoCo kinematic tree, tyre and drive forces in a callback.

Model (generated from the vehicle by :func:`vehicle_mjcf`; nothing is written per vehicle)::

    world -> unit 0 (slide x, slide y, hinge z, all at its mass centre)
          -> unit 1 (hinge z at unit 0's rear hitch) -> unit 2 (hinge z at unit 1's) -> ...

    qpos = (x, y, psi, phi_1..phi_{N-1}),   qvel = (x', y', r, dphi_1..dphi_{N-1})

Each unit is a body whose frame is the unit frame of ``scenarios/_vehicle.py`` (x forward, y left;
unit 0's origin its mass centre, a coupled unit's origin its front hitch), with its mass centre
at ``cm_x_m`` on its axis (``<inertial pos=...>``) and ``diaginertia = I I I`` (only the yaw
inertia acts in the plane; equal values satisfy MuJoCo's A + B >= C). Gravity is zero, contacts
and constraints are disabled: the road is the plane of the two slides.

Forces, all set in ``mjcb_control`` at every evaluation of the equations (every RK4 stage):

* Tyres. ``mj_objectVelocity`` (body frame, local axes) gives each unit's yaw rate r and the
  velocity (u, v) of its origin; a wheel at (x, y) of the unit rolls with (u - r y, v + r x), so
  tan(slip) = (v + r x) / (u - r y), and the shared tyre plug-in gives its lateral force S along
  the unit's y axis. The wheels of one unit sum to one force along its y axis at its origin and
  one yaw moment sum(x S), which ``mj_applyFT`` turns into generalized forces f.
* Forward speed. u0 = e_x . p0' = V on unit 0's mass centre p0 is a nonholonomic constraint
  whose reaction is the drive force D along e_x at p0, with generalized direction g = J^T
  (``mj_applyFT`` of a unit force e_x at p0). Differentiating, u0' = g . qacc + v0 r0 (the
  ``(e_x)' . p0'`` term; p0 lies on every joint axis of unit 0, so J' qvel adds nothing else), and
  qacc = M^-1 (f - c + g D) with c = ``qfrc_bias``. One ``mj_solveM`` on the two right-hand sides
  g and f - c gives D exactly::

      D = (a - v0 r0 - g . M^-1 (f - c)) / (g . M^-1 g),   a = -beta (u0(t_n) - V)

  ``f + g D`` is written over ``qfrc_passive`` (the model has no passive forces of its own;
  the callback is ``mjcb_control`` because in ``mjcb_passive`` ``qfrc_bias`` is still stale).
  The Baumgarte term a removes the integrator's drift of u0. It is held over each step, from
  the error at the step's start: u0 at RK4's intermediate stages is off by O(h^2) (u0 is
  nonlinear in psi, x', y'), and feeding that back made the drift worse, not better (measured).
  With the default beta = 1/h the error left after each step is that step's own truncation
  error; it is then removed by projecting qvel onto u0 = V along M^-1 g (the velocity change
  an impulse of the drive force at p0 would cause), so every sampled state has u0 = V to
  rounding.

Integration: MuJoCo's RK4 (``mj_step``; ``mj_step1``/``mj_step2`` would fall back to Euler).
Samples fall on steps, without interpolation: each interval between two sample times is split
into ``ceil(interval / step_s)`` equal steps, so the step is at most ``step_s`` (exactly
``step_s`` for the default 0.01 s samples at the default 0.01 s step).

Divergence (contract item 3) never raises through MuJoCo: the callback records a wheel whose
longitudinal velocity is not positive, a non-finite force or an arithmetic error, writes zero
forces and returns; after every step the loop checks that record, the articulation angles against
``JACKKNIFE_RAD`` and the finiteness of the state, and stops. Its time has the resolution of one
step (the time of the RK4 stage that left the range, or the end of the step). MuJoCo's
auto-reset on a bad acceleration is disabled (it would silently restart the motion). Any other
exception in the callback (a bug) is kept and re-raised after MuJoCo returns.

The callback is process-global: :func:`control_callback` installs it only while a run (or the
output evaluation) steps and always restores the previous one; a lock makes runs in several
threads of one process take turns (use processes to run them in parallel). It works on plain
floats (``tolist`` once per array, bound functions as locals,
preallocated buffers, the tyre law as a plain-float function generated from the plug-in).
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
import xml.etree.ElementTree as ElementTree
from collections.abc import Callable, Iterator

import mujoco
import numpy as np
from combistab.scenarios import lumped_wheels

from ._engine import JACKKNIFE, JACKKNIFE_RAD, NON_FINITE, ROLLING_BACK, Engine, Status
from ._tyre import TyreModel, tyre_model

_SIDE_NAMES = {1: "L", -1: "R"}
_BODY, _XBODY = mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_XBODY


def _site_name(vehicle, wheel) -> str:
    """``<unit>.axle<k>.<L|R>``: the wheel's site, and its name in the tyre outputs."""
    return f"{vehicle.units[wheel.unit_index].name}.axle{wheel.axle_index}.{_SIDE_NAMES[wheel.side]}"


def vehicle_mjcf(vehicle, *, step_s: float = 0.01) -> str:
    """The MJCF text of ``vehicle``: one body per unit, nested along the chain.

    Bodies are named after the units; joints are ``x``, ``y``, ``psi`` (unit 0) and ``phi_i``
    (unit i's hinge at its front hitch). Sites: ``<unit>.axle<k>.<L|R>`` at each lumped wheel,
    ``<unit>.rear_hitch`` and ``<unit>.front_hitch`` at the hitch points. Lengths in m, masses in
    kg, inertias in kg m^2, ``step_s`` (the RK4 step) in s.
    """
    root = ElementTree.Element("mujoco", model=vehicle.name)
    option = ElementTree.SubElement(root, "option", timestep=repr(step_s), integrator="RK4", gravity="0 0 0")
    ElementTree.SubElement(option, "flag", contact="disable", constraint="disable", autoreset="disable")
    parent = ElementTree.SubElement(root, "worldbody")
    wheels = lumped_wheels(vehicle)
    previous = None
    for i, unit in enumerate(vehicle.units):
        position = "0 0 0" if previous is None else f"{previous.rear_hitch_x_m!r} 0 0"
        body = ElementTree.SubElement(parent, "body", name=unit.name, pos=position)
        if previous is None:
            ElementTree.SubElement(body, "joint", name="x", type="slide", axis="1 0 0")
            ElementTree.SubElement(body, "joint", name="y", type="slide", axis="0 1 0")
            ElementTree.SubElement(body, "joint", name="psi", type="hinge", axis="0 0 1")
        else:
            ElementTree.SubElement(body, "joint", name=f"phi_{i}", type="hinge", axis="0 0 1")
            ElementTree.SubElement(body, "site", name=f"{unit.name}.front_hitch", pos="0 0 0")
        inertia = repr(unit.yaw_inertia_kg_m2)
        ElementTree.SubElement(
            body,
            "inertial",
            pos=f"{unit.cm_x_m!r} 0 0",
            mass=repr(unit.mass_kg),
            diaginertia=f"{inertia} {inertia} {inertia}",
        )
        for wheel in wheels:
            if wheel.unit_index == i:
                position = f"{wheel.x_m!r} {wheel.y_m!r} 0"
                ElementTree.SubElement(body, "site", name=_site_name(vehicle, wheel), pos=position)
        if unit.rear_hitch_x_m is not None:
            hitch = f"{unit.rear_hitch_x_m!r} 0 0"
            ElementTree.SubElement(body, "site", name=f"{unit.name}.rear_hitch", pos=hitch)
        parent, previous = body, unit
    ElementTree.indent(root)
    return ElementTree.tostring(root, encoding="unicode")


def float_lateral_force(model: TyreModel) -> Callable[[float, float, float, float], float]:
    """The plug-in's ``lateral_force`` as a plain-float function, generated from the plug-in.

    The law is evaluated once on SymPy symbols (item 1 of the
    :class:`~combistab.engines.TyreModel` contract) and ``lambdify``'d to the ``math`` module:
    the plug-in's own expression, without its per-call dispatch on argument types (measured
    ~0.2 us instead of ~2.7 us a call; six calls per stage were most of the callback's time).
    (tan_slip, load_N, cornering_stiffness_N_per_rad, mu) -> S [N], as ``lateral_force``.
    """
    import sympy

    arguments = sympy.symbols("tan_slip load_N cornering_stiffness_N_per_rad mu", real=True)
    return sympy.lambdify(arguments, model.lateral_force(*arguments), modules="math", cse=True)


_CALLBACK_LOCK = threading.RLock()
"""Held while a callback of this module is installed: MuJoCo has one ``mjcb_control`` per process."""


@contextlib.contextmanager
def control_callback(callback: Callable | None) -> Iterator[None]:
    """Install ``callback`` as MuJoCo's process-global ``mjcb_control``; always restore the old one.

    Runs in other threads of the process wait (the lock is reentrant within one thread), so
    threaded batch workers get serial, correct runs instead of each other's forces.
    """
    with _CALLBACK_LOCK:
        previous = mujoco.get_mjcb_control()
        mujoco.set_mjcb_control(callback)
        try:
            yield
        finally:
            mujoco.set_mjcb_control(previous)


class _OutOfRange(Exception):
    """Raised (and caught) inside the callback when the motion leaves the model's range."""


class _Probe:
    """The callback's inputs and record for one MjData.

    ``speed_rate`` [m/s^2] is the Baumgarte acceleration a the callback imposes on u0 (set by
    the stepping loop). The callback fills ``tan_slip`` (n_tyres,), ``tyre_force`` (n_tyres,) [N]
    and ``drive_force`` [N] at each call, counts ``calls``, and keeps the first ``trouble``
    ``(time [s], reason)`` and the first unexpected ``error``.
    """

    def __init__(self, n_tyres: int):
        self.speed_rate = 0.0
        self.tan_slip = [0.0] * n_tyres
        self.tyre_force = [0.0] * n_tyres
        self.drive_force = 0.0
        self.calls = 0
        self.trouble: tuple[float, str] | None = None
        self.error: BaseException | None = None


class MujocoEngine(Engine):
    """The vehicle as a MuJoCo model, integrated by MuJoCo's RK4 (see the module docstring).

    Parameters
    ----------
    vehicle : Vehicle
        Every axle must carry a positive static load (each lumped wheel is one tyre output).
    step_s : float, keyword-only
        Largest RK4 step [s]; default 0.01.
    baumgarte_per_s : float or None, keyword-only
        Rate beta [1/s] at which a drift of the forward speed from V is removed, in
        [0, 2 / step_s) for a stable correction; None (default) is 1 / step_s, which removes the
        error at the start of each step within that step.

    Attributes
    ----------
    mjcf : str
        The generated MJCF text. ``model`` : the compiled ``mujoco.MjModel`` (built once;
        ``opt.timestep`` is set per sample interval of a run).
    """

    name = "mujoco"

    def __init__(self, vehicle, *, step_s: float = 0.01, baumgarte_per_s: float | None = None):
        super().__init__(vehicle)
        if not (step_s > 0 and math.isfinite(step_s)):
            raise ValueError(f"step_s must be a finite number > 0 s, got {step_s!r}")
        beta = 1.0 / step_s if baumgarte_per_s is None else baumgarte_per_s
        if not 0 <= beta * step_s < 2:
            raise ValueError(
                f"baumgarte_per_s must be in [0, 2 / step_s) = [0, {2 / step_s:g}), got {beta!r}"
            )
        towing_cm_x = vehicle.units[0].cm_x_m
        if towing_cm_x != 0.0:
            raise ValueError(
                f"units[0].cm_x_m must be 0 (the mass centre is its origin), got {towing_cm_x!r}"
            )
        self.step_s, self.baumgarte_per_s = float(step_s), float(beta)
        wheels = lumped_wheels(vehicle)
        names = [_site_name(vehicle, wheel) for wheel in wheels]
        if names != self.vehicle_tyres():
            missing = sorted(set(self.vehicle_tyres()) - set(names))
            raise ValueError(f"every axle needs a positive static load; no lumped wheel for {missing}")
        self.mjcf = vehicle_mjcf(vehicle, step_s=self.step_s)
        self.model = mujoco.MjModel.from_xml_string(self.mjcf)
        self._n_angles = len(vehicle.units) - 1
        self._body_ids = [mujoco.mj_name2id(self.model, _BODY, unit.name) for unit in vehicle.units]
        laws = {name: float_lateral_force(tyre_model(name)) for name in {w.tyre_model for w in wheels}}
        # Per wheel, plain numbers: (index, unit, x [m], y [m], law, load [N], stiffness [N/rad], mu).
        self._wheels = []
        for k, w in enumerate(wheels):
            stiffness = w.cornering_stiffness_N_per_rad
            self._wheels.append(
                (k, w.unit_index, w.x_m, w.y_m, laws[w.tyre_model], w.load_N, stiffness, w.mu)
            )

    def _control(self, data: mujoco.MjData, probe: _Probe) -> Callable[[mujoco.MjModel, mujoco.MjData], None]:
        """The ``mjcb_control`` function for ``data``: tyre and drive forces into qfrc_passive."""
        model, nv = self.model, self.model.nv
        object_velocity, apply_ft, solve_m = mujoco.mj_objectVelocity, mujoco.mj_applyFT, mujoco.mj_solveM
        zero, dot, sub, add_to_scaled = mujoco.mju_zero, mujoco.mju_dot, mujoco.mju_sub, mujoco.mju_addToScl
        isfinite = math.isfinite
        xbody = int(_XBODY)  # the body frame (mjOBJ_BODY would be the inertial, mass-centre frame)
        qfrc, bias, xmat = data.qfrc_passive, data.qfrc_bias, data.xmat
        # Per unit: body id, buffers for its velocity (rot; lin, local axes), force and torque
        # (world axes), its origin (a view of xpos), and its wheels (index, x, y, law, Q, C, mu).
        units = []
        for i, body in enumerate(self._body_ids):
            wheels = [(k, x, y, law, q, c, mu) for k, unit, x, y, law, q, c, mu in self._wheels if unit == i]
            units.append((body, np.zeros(6), np.zeros(3), np.zeros(3), data.xpos[body], wheels))
        body0, origin0 = units[0][0], units[0][4]
        unit_force, no_torque = np.zeros(3), np.zeros(3)
        rhs, solution = np.zeros((2, nv)), np.zeros((2, nv))
        constraint_row, free_force = rhs  # g and f - c
        inverse_constraint, inverse_free = solution  # M^-1 g and M^-1 (f - c)
        tan_slip, tyre_force = probe.tan_slip, probe.tyre_force

        def control(m, d):
            probe.calls += 1
            try:
                rot = xmat.tolist()
                zero(qfrc)
                for body, velocity, force, torque, origin, wheels in units:
                    object_velocity(model, data, xbody, body, velocity, 1)
                    _, _, r, u, v, _ = velocity.tolist()
                    lateral = moment = 0.0
                    for k, x, y, law, load, stiffness, mu in wheels:
                        longitudinal = u - r * y
                        if not longitudinal > 0.0:
                            raise _OutOfRange(ROLLING_BACK if longitudinal <= 0.0 else NON_FINITE)
                        t = (v + r * x) / longitudinal
                        s = law(t, load, stiffness, mu)
                        tan_slip[k], tyre_force[k] = t, s
                        lateral += s
                        moment += x * s
                    _, yx, _, _, yy, _, _, yz, _ = rot[body]
                    force[:] = (lateral * yx, lateral * yy, lateral * yz)
                    torque[2] = moment
                    apply_ft(model, data, force, torque, origin, body, qfrc)
                    if body == body0:
                        r0, v0 = r, v
                xx, _, _, xy, _, _, xz, _, _ = rot[body0]
                unit_force[:] = (xx, xy, xz)
                zero(constraint_row)
                apply_ft(model, data, unit_force, no_torque, origin0, body0, constraint_row)
                sub(free_force, qfrc, bias)
                solve_m(model, data, solution, rhs)
                drive = (probe.speed_rate - v0 * r0 - dot(constraint_row, inverse_free)) / dot(
                    constraint_row, inverse_constraint
                )
                if not isfinite(drive):
                    raise _OutOfRange(NON_FINITE)
                add_to_scaled(qfrc, constraint_row, drive)
                probe.drive_force = drive
            except (_OutOfRange, ArithmeticError, ValueError) as error:
                zero(qfrc)
                if probe.trouble is None:
                    probe.trouble = (data.time, str(error) if isinstance(error, _OutOfRange) else repr(error))
            except BaseException as error:  # a bug: stop stepping, re-raise once MuJoCo returns
                zero(qfrc)
                if probe.error is None:
                    probe.error = error

        return control

    def _set_state(self, data: mujoco.MjData, speed: float, state) -> None:
        """Write the common ``state`` (n_states,) into qpos, qvel at x = y = psi = 0 [m, rad].

        The motion does not depend on the heading, so every run and output starts from psi = 0,
        where (x', y') = (V, v).
        """
        n = self._n_angles
        state = [float(value) for value in state]
        data.qpos[:] = [0.0, 0.0, 0.0, *state[:n]]
        data.qvel[:] = [speed, state[n], state[n + 1], *state[n + 2 :]]

    @staticmethod
    def _common_state(qpos: list[float], qvel: list[float]) -> list[float]:
        """The common state (phi, v, r, dphi) from qpos, qvel, with v = e_y . p0'."""
        psi = qpos[2]
        lateral = -math.sin(psi) * qvel[0] + math.cos(psi) * qvel[1]
        return [*qpos[3:], lateral, qvel[2], *qvel[3:]]

    def _run_impl(self, speed, initial_state, duration, sample_times, budget_s):
        """Step RK4 from ``initial_state`` through ``sample_times`` (n_t,) [s]; see the contract.

        ``cost``: ``steps``, ``callback_calls`` (one per RK4 stage) and, as diagnostics,
        ``max_speed_error_mps``, the largest |u0 - V| [m/s] of any sampled or stepped state
        (after the projection), and ``max_step_drift_mps``, the largest |u0 - V| a single step
        left before the projection removed it (see the module docstring).
        """
        deadline = time.perf_counter() + budget_s
        model = self.model
        data = mujoco.MjData(model)
        self._set_state(data, speed, initial_state)
        probe = _Probe(len(self._wheels))
        states = np.zeros((len(sample_times), len(initial_state)))
        states[0] = initial_state
        qpos, qvel = data.qpos, data.qvel
        step, perf_counter = mujoco.mj_step, time.perf_counter
        isfinite, cos, sin = math.isfinite, math.cos, math.sin
        beta = self.baumgarte_per_s
        solve_m = mujoco.mj_solveM
        row_matrix = np.zeros((1, model.nv))
        row, row_solution = row_matrix[0], np.zeros((1, model.nv))
        steps, recorded, speed_error, step_drift = 0, 1, 0.0, 0.0
        status, message = Status.COMPLETED, ""
        if max(map(abs, initial_state[: self._n_angles]), default=0.0) >= JACKKNIFE_RAD:
            message = f"diverged at t = 0.0000 s: {JACKKNIFE}"
            cost = {"steps": 0, "callback_calls": 0, "max_speed_error_mps": 0.0, "max_step_drift_mps": 0.0}
            return sample_times[:1], states[:1], Status.DIVERGED, message, cost
        with control_callback(self._control(data, probe)):
            for i in range(1, len(sample_times)):
                interval = float(sample_times[i] - sample_times[i - 1])
                n_steps = max(1, math.ceil(interval / self.step_s - 1e-9))
                model.opt.timestep = interval / n_steps
                for _ in range(n_steps):
                    step(model, data)
                    steps += 1
                    if probe.error is not None:
                        raise probe.error
                    q, u = qpos.tolist(), qvel.tolist()
                    if probe.trouble is not None:
                        message = "diverged at t = {:.4f} s: {}".format(*probe.trouble)
                    elif not isfinite(sum(q) + sum(u)):
                        message = f"diverged at t = {data.time:.4f} s: {NON_FINITE}"
                    elif max(map(abs, q[3:]), default=0.0) >= JACKKNIFE_RAD:
                        message = f"diverged at t = {data.time:.4f} s: {JACKKNIFE}"
                    elif perf_counter() > deadline:
                        status = Status.TIMEOUT
                        break
                    if message:
                        status = Status.DIVERGED
                        break
                    error = cos(q[2]) * u[0] + sin(q[2]) * u[1] - speed
                    step_drift = max(step_drift, abs(error))
                    if error != 0.0:
                        # Projection onto u0 = V by the impulse of the drive force at p0:
                        # d qvel = M^-1 g dP with g . d qvel = -error (exact for any M used).
                        row[0], row[1] = cos(q[2]), sin(q[2])
                        solve_m(model, data, row_solution, row_matrix)
                        qvel -= row_solution[0] * (error / float(row @ row_solution[0]))
                        u = qvel.tolist()
                        error = cos(q[2]) * u[0] + sin(q[2]) * u[1] - speed
                    speed_error = max(speed_error, abs(error))
                    probe.speed_rate = -beta * error
                if status is not Status.COMPLETED:
                    break
                states[i] = self._common_state(q, u)
                recorded += 1
        cost = {
            "steps": steps,
            "callback_calls": probe.calls,
            "max_speed_error_mps": speed_error,
            "max_step_drift_mps": step_drift,
        }
        return sample_times[:recorded], states[:recorded], status, message, cost

    def _outputs(self, speed: float, states: np.ndarray):
        """Slip angles [rad], tyre forces [N] and drive force [N] as the callback computes them.

        Each state is set at psi = 0 with u0 = V (so the Baumgarte term is zero) and ``mj_forward``
        runs with the callback installed; its record is read back. Rows from a state outside the
        model's range on are NaN. Shapes (n_t, n_tyres), (n_t, n_tyres), (n_t,).
        """
        n_tyres = len(self._wheels)
        slips, forces = np.zeros((len(states), n_tyres)), np.zeros((len(states), n_tyres))
        drive = np.zeros(len(states))
        data = mujoco.MjData(self.model)
        probe = _Probe(n_tyres)
        with control_callback(self._control(data, probe)):
            for j, state in enumerate(states):
                self._set_state(data, speed, state)
                mujoco.mj_forward(self.model, data)
                if probe.error is not None:
                    raise probe.error
                if probe.trouble is not None:
                    slips[j:], forces[j:], drive[j:] = np.nan, np.nan, np.nan
                    break
                slips[j], forces[j], drive[j] = probe.tan_slip, probe.tyre_force, probe.drive_force
        return np.arctan(slips), forces, drive
