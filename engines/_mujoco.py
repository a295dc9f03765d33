"""The MuJoCo engine: the vehicle as a MuJoCo kinematic tree, tyre and drive forces in MuJoCo itself.

By default (``forces="plugin"``) the model carries the engine plugin ``combistab.tyres``
(:mod:`._mujoco_plugin`; what it computes is the C template's header), which applies the same
forces as the callback below inside ``mj_step``: runs are MuJoCo stepping alone, by
``mujoco.rollout`` (:mod:`._mujoco_rollout`), several cases at once on all cores
(:meth:`MujocoEngine.run_many`). The callback (``forces="compiled"`` or ``"python"``) is the
reference the plugin is tested against; the rest of this docstring describes it.

Lateral runs (``run(..., steer=SteerInput, motion=True)``; the plugin only: the callback variants
have ``lateral = False`` and refuse them with a message saying so). The model is the engine's own
with the steer table as a custom numeric element (:func:`vehicle_mjcf`'s ``steer``; the plugin
evaluates delta(t) at each RK4 stage's time, see :mod:`._mujoco_plugin`), run by the same
``mujoco.rollout`` path as :meth:`MujocoEngine.run_many`. The motion (:meth:`MujocoEngine._motion`)
comes from MuJoCo's bodies at the sampled states, each set with its time and ``mj_forward`` then
``mj_rnePostConstraint``: mass-centre positions ``xipos``, headings from ``xmat``, accelerations by
``mj_objectAcceleration`` at each body's mass centre and origin, along the unit's y axis (an axle
centre's from its body's origin and yaw acceleration: rigid-body kinematics, as MuJoCo does for a
site; no sites are added, so the model is the engine's usual one). The run records its model and
its rollout (times, qpos, qvel) under its states array, so that :meth:`MujocoEngine._outputs` and
``_motion``, which the base class calls with that very array, evaluate the steered model at the
samples' times: the steered wheels' slip is alpha - delta there, as in the run.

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

* Tyres. MuJoCo's ``cvel`` (each body's yaw rate r and linear velocity at the root's subtree
  mass centre c, world axes) and ``xmat`` give the velocity (u, v) of each unit's origin p along
  its own axes (that of p = lin + r k x (p - c), what ``mj_objectVelocity`` computes); a wheel at
  (x, y) of the unit rolls with (u - r y, v + r x), so tan(slip) = (v + r x) / (u - r y), and the
  shared tyre plug-in gives its lateral force S along the unit's y axis. The wheels of one unit
  sum to one force F along its y axis at p and one yaw moment sum(x S) about p. Generalized
  forces f by virtual work on the planar chain, units from the last forward: each hinge (axis z,
  at MuJoCo's ``xanchor``) takes the moment about its anchor of the forces and moments of its
  subtree, the slides x, y the subtree's force. That is ``mj_applyFT``'s J^T (checked against
  the model's joints when the engine is built; the independent model's accelerations agree to
  rounding), without one call per unit (1.8 us each: half of the Python callback at 8 units).
  With ``forces="compiled"`` this arithmetic, and g and f - c below, run as C generated
  for the model (:func:`tyre_kernel_source`: the indices, wheel positions and each wheel's law,
  the plug-in's SymPy expression by ``sympy.ccode``, as constants), compiled once per model and
  called through ``ctypes``; its Python twin (``forces="python"``) is the reference it is tested
  against (4e-14) and needs no C compiler.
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
threads of one process take turns (use processes to run them in parallel). Per call on an
8-unit chain (24 wheels), measured: 3.3 us with the compiled tyre forces (2.9 us on two units),
16.5 us with the Python twin (plain floats: ``tolist`` once per array, bound functions as
locals, preallocated buffers, each wheel's law as a plain-float function of tan(slip) generated
from the plug-in with the wheel's numbers in it), 28 us with one ``mj_objectVelocity`` and
``mj_applyFT`` per unit and the law's parameters passed per call (before issue 12). 60 s
simulated on 8 units: 0.18 s of CPU compiled, 0.52 s with the twin.
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import threading
import time
import weakref
import xml.etree.ElementTree as ElementTree
from collections.abc import Callable, Iterator

import mujoco
import numpy as np
from combistab.derive import CompilationError, cached_shared_library, default_cache_dir
from combistab.scenarios import SteerInput, lumped_wheels

from ._engine import JACKKNIFE, JACKKNIFE_RAD, NON_FINITE, ROLLING_BACK, Engine, Motion, Status
from ._mujoco_plugin import (
    INSTANCE_NAME,
    PLUGIN_NAME,
    STATE_FIELDS,
    STEER_NUMERIC,
    PluginWheel,
    load_plugin,
    plugin_config,
    steer_table,
)
from ._mujoco_rollout import RolloutRun, initial_full_state, rollout_runs
from ._tyre import TyreModel, tyre_model

_SIDE_NAMES = {1: "L", -1: "R"}
_BODY = mujoco.mjtObj.mjOBJ_BODY
_XBODY = mujoco.mjtObj.mjOBJ_XBODY


def _site_name(vehicle, wheel) -> str:
    """``<unit>.axle<k>.<L|R>``: the wheel's site, and its name in the tyre outputs."""
    return f"{vehicle.units[wheel.unit_index].name}.axle{wheel.axle_index}.{_SIDE_NAMES[wheel.side]}"


def vehicle_mjcf(
    vehicle,
    *,
    step_s: float = 0.01,
    plugin: dict[str, str] | None = None,
    keyframe: tuple[list[float], list[float]] | None = None,
    steer=None,
) -> str:
    """The MJCF text of ``vehicle``: one body per unit, nested along the chain.

    Bodies are named after the units; joints are ``x``, ``y``, ``psi`` (unit 0) and ``phi_i``
    (unit i's hinge at its front hitch). Sites: ``<unit>.axle<k>.<L|R>`` at each lumped wheel,
    ``<unit>.rear_hitch`` and ``<unit>.front_hitch`` at the hitch points. Lengths in m, masses in
    kg, inertias in kg m^2, ``step_s`` (the RK4 step) in s.

    ``plugin``: the attributes of a ``combistab.tyres`` instance (:func:`plugin_config`); the
    model then carries the tyres and the drive itself: the instance, a site ``<unit 0>.drive`` at
    unit 0's origin and the actuator ``drive`` (the plugin's drive force along unit 0's x axis).
    ``keyframe``: (qpos, qvel) of keyframe 0, ``start``. ``steer``: a
    :class:`~combistab.scenarios.SteerInput` whose table (:func:`~._mujoco_plugin.steer_table`) the
    model carries as the custom numeric :data:`~._mujoco_plugin.STEER_NUMERIC` (``plugin`` must
    then name it: :meth:`MujocoEngine.plugin_attributes` with ``steer=True``).
    """
    root = ElementTree.Element("mujoco", model=vehicle.name)
    if steer is not None:
        table = steer_table(steer)
        custom = ElementTree.SubElement(root, "custom")
        data = " ".join(repr(float(v)) for v in table)
        ElementTree.SubElement(custom, "numeric", name=STEER_NUMERIC, size=str(len(table)), data=data)
    if plugin is not None:
        extension = ElementTree.SubElement(root, "extension")
        declared = ElementTree.SubElement(extension, "plugin", plugin=PLUGIN_NAME)
        instance = ElementTree.SubElement(declared, "instance", name=INSTANCE_NAME)
        for key, value in plugin.items():
            ElementTree.SubElement(instance, "config", key=key, value=value)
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
            if plugin is not None:
                ElementTree.SubElement(body, "site", name=f"{unit.name}.drive", pos="0 0 0")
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
    if plugin is not None:
        actuator = ElementTree.SubElement(root, "actuator")
        towing = vehicle.units[0].name
        ElementTree.SubElement(
            actuator,
            "plugin",
            name="drive",
            plugin=PLUGIN_NAME,
            instance=INSTANCE_NAME,
            site=f"{towing}.drive",
            gear="1 0 0 0 0 0",
        )
    if keyframe is not None:
        qpos, qvel = keyframe
        key = ElementTree.SubElement(ElementTree.SubElement(root, "keyframe"), "key", name="start")
        key.set("qpos", " ".join(repr(float(v)) for v in qpos))
        key.set("qvel", " ".join(repr(float(v)) for v in qvel))
    ElementTree.indent(root)
    return ElementTree.tostring(root, encoding="unicode")


def wheel_lateral_force(
    model: TyreModel, load_N: float, cornering_stiffness_N_per_rad: float, mu: float
) -> Callable[[float], float]:
    """One wheel's lateral force S [N] as a plain-float function of tan(slip), from the plug-in.

    The law is evaluated once on a SymPy symbol with the wheel's load, stiffness and friction (item
    1 of the :class:`~combistab.engines.TyreModel` contract) and ``lambdify``'d to the ``math``
    module: the plug-in's own expression, its constants folded, without the plug-in's per-call
    dispatch on argument types (measured 0.14 us a call).
    """
    import sympy

    tan_slip = sympy.Symbol("tan_slip", real=True)
    expression = model.lateral_force(tan_slip, load_N, cornering_stiffness_N_per_rad, mu)
    return sympy.lambdify(tan_slip, expression, modules="math", cse=True)


def tyre_kernel_source(engine: MujocoEngine) -> str:
    """C source of ``int tyre_forces(cvel, xmat, xpos, xanchor, com, bias, qfrc, rhs, tan_slip,
    tyre_force, unit0)`` for ``engine``'s model: what :meth:`MujocoEngine._python_tyre_forces`
    computes, with the body, joint and dof indices, the wheel positions and each wheel's law (the
    plug-in's SymPy expression with the wheel's numbers, its common subexpressions shared, by
    ``sympy.ccode``) as constants. Arguments are MuJoCo's arrays (``com``: the root's
    ``subtree_com``, ``bias``: ``qfrc_bias`` c) and the outputs: f over qfrc, g and f - c in
    rhs (2, nv; g the generalized direction of a unit force along unit 0's x axis at its origin),
    per wheel tan(slip) and force [N], and unit 0's (r, v). Returns 0, or 1 (2) when a wheel's
    longitudinal velocity is <= 0 (not finite), at the first such wheel.
    """
    import sympy

    t = sympy.Symbol("t", real=True)
    lines = [
        "#include <math.h>",
        "#ifndef M_PI",
        "#define M_PI 3.14159265358979323846",
        "#endif",
        "int tyre_forces(const double* cvel, const double* xmat, const double* xpos,",
        "                const double* xanchor, const double* com, const double* bias, double* qfrc,",
        "                double* rhs, double* tan_slip, double* tyre_force, double* unit0)",
        "{",
        "  double force_x = 0.0, force_y = 0.0, torque = 0.0, r = 0.0, v = 0.0;",
        "  double px, py, vx, vy, xx, yx, xy, yy, u, lateral, moment, longitudinal, s, fx, fy;",
    ]
    wheels, laws = lumped_wheels(engine.vehicle), {}
    for i in reversed(range(len(engine.vehicle.units))):
        body, (dof, joint) = engine._body_ids[i], engine._hinges[i]
        c, p, m = 6 * body, 3 * body, 9 * body  # the body's rows of cvel, xpos, xmat
        lines += [
            f"  /* unit {i}: {engine.vehicle.units[i].name} */",
            f"  r = cvel[{c + 2}]; px = xpos[{p}]; py = xpos[{p + 1}];",
            f"  vx = cvel[{c + 3}] - r * (py - com[1]); vy = cvel[{c + 4}] + r * (px - com[0]);",
            f"  xx = xmat[{m}]; yx = xmat[{m + 1}]; xy = xmat[{m + 3}]; yy = xmat[{m + 4}];",
            "  u = xx * vx + xy * vy; v = yx * vx + yy * vy;",
            "  lateral = 0.0; moment = 0.0;",
        ]
        for k, w in enumerate(wheels):
            if w.unit_index != i:
                continue
            key = (w.tyre_model, w.load_N, w.cornering_stiffness_N_per_rad, w.mu)
            if key not in laws:  # left and right wheels, repeated units share it
                law = tyre_model(key[0]).lateral_force(t, *key[1:])
                laws[key] = sympy.cse(law, symbols=sympy.numbered_symbols("c"))
            definitions, (force,) = laws[key]
            lines += [
                f"  longitudinal = u - r * {w.y_m!r};",
                "  if (!(longitudinal > 0.0)) return longitudinal <= 0.0 ? 1 : 2;",
                "  {",
                f"    const double t = (v + r * {w.x_m!r}) / longitudinal;",
                *(f"    const double {name} = {sympy.ccode(value)};" for name, value in definitions),
                f"    s = {sympy.ccode(force)};",
                f"    tan_slip[{k}] = t; tyre_force[{k}] = s;",
                "  }",
                f"  lateral += s; moment += {w.x_m!r} * s;",
            ]
        lines += [
            "  fx = lateral * yx; fy = lateral * yy;",
            "  force_x += fx; force_y += fy; torque += moment + px * fy - py * fx;",
            f"  qfrc[{dof}] = torque - (xanchor[{3 * joint}] * force_y"
            f" - xanchor[{3 * joint + 1}] * force_x);",
        ]
    nv = engine.model.nv
    body, (dof, joint) = engine._body_ids[0], engine._hinges[0]
    lines += [
        "  qfrc[0] = force_x; qfrc[1] = force_y;",
        "  unit0[0] = r; unit0[1] = v;",
        "  /* g, a unit force along unit 0's x axis at its origin (mj_applyFT's J^T), and f - c */",
        f"  for (int k = 0; k < {nv}; k++) {{ rhs[k] = 0.0; rhs[{nv} + k] = qfrc[k] - bias[k]; }}",
        f"  rhs[0] = xmat[{9 * body}]; rhs[1] = xmat[{9 * body + 3}];",
        f"  rhs[{dof}] = (xpos[{3 * body}] - xanchor[{3 * joint}]) * xmat[{9 * body + 3}]"
        f" - (xpos[{3 * body + 1}] - xanchor[{3 * joint + 1}]) * xmat[{9 * body}];",
        "  return 0;",
        "}",
    ]
    return "\n".join(lines) + "\n"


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
        self.tan_slip = np.zeros(n_tyres)
        self.tyre_force = np.zeros(n_tyres)
        self.drive_force = 0.0
        self.calls = 0
        self.trouble: tuple[float, str] | None = None
        self.error: BaseException | None = None


class _LateralRun:
    """What a lateral run leaves for ``_outputs`` and ``_motion``: its model, its
    :class:`RolloutRun` (times, qpos, qvel at the samples) and its steer input (or None)."""

    def __init__(self, model: mujoco.MjModel, run: RolloutRun, steer):
        self.model, self.run, self.steer = model, run, steer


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
    forces : {"plugin", "compiled", "python"}, keyword-only
        Where the tyre and drive forces are computed: the MuJoCo engine plugin
        ``combistab.tyres`` in C (default: MuJoCo steps alone, and :meth:`run_many` runs cases
        as one ``mujoco.rollout`` batch on all cores; :mod:`._mujoco_plugin`), or a Python
        ``mjcb_control`` callback calling C generated for the model (``"compiled"``) or doing
        the arithmetic in Python (``"python"``), the references the plugin is tested against.
        The plugin and ``"compiled"`` need ``gcc`` or ``$CC``, as native's compiled equations do.

    Attributes
    ----------
    plugin_library : Path or None
        The ``combistab.tyres`` library the model uses (None without the plugin).
    lateral : bool
        True with the plugin (steer input and motion, :meth:`run`'s ``steer`` and ``motion``).
    mjcf : str
        The generated MJCF text. ``model`` : the compiled ``mujoco.MjModel`` (built once;
        ``opt.timestep`` is set per sample interval of a run).
    """

    name = "mujoco"

    FORCES = ("plugin", "compiled", "python")
    """The implementations of the tyre and drive forces (see ``forces``)."""

    lateral = True
    """With the plugin (the default); an engine with a callback sets False (see :meth:`run`)."""

    def __init__(
        self, vehicle, *, step_s: float = 0.01, baumgarte_per_s: float | None = None, forces: str = "plugin"
    ):
        super().__init__(vehicle)
        if forces not in self.FORCES:
            raise ValueError(f"Invalid forces {forces!r}. Valid values: {list(self.FORCES)}")
        self.forces = forces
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
        self.runs_in_parallel = self.lateral = forces == "plugin"
        # Per lateral run, what _outputs and _motion need, under id(states) (see the module docstring).
        self._lateral_runs: dict[int, tuple[weakref.ref, _LateralRun]] = {}
        self.plugin_library = load_plugin() if forces == "plugin" else None
        # Each run sets its own speed in the plugin state; the attribute (1 m/s) is the default.
        plugin = self.plugin_attributes(1.0) if forces == "plugin" else None
        self.mjcf = vehicle_mjcf(vehicle, step_s=self.step_s, plugin=plugin)
        self.model = mujoco.MjModel.from_xml_string(self.mjcf)
        self._n_angles = len(vehicle.units) - 1
        self._body_ids = [mujoco.mj_name2id(self.model, _BODY, unit.name) for unit in vehicle.units]
        # Per wheel: (index, unit, x [m], y [m], its lateral force as a function of tan(slip)); one
        # function per distinct (model, Q, C, mu): left and right wheels, repeated units share it.
        keys = [(w.tyre_model, w.load_N, w.cornering_stiffness_N_per_rad, w.mu) for w in wheels]
        laws = {key: wheel_lateral_force(tyre_model(key[0]), *key[1:]) for key in dict.fromkeys(keys)}
        self._wheels = [
            (k, w.unit_index, w.x_m, w.y_m, laws[key])
            for k, (w, key) in enumerate(zip(wheels, keys, strict=True))
        ]
        self._hinges = self._hinge_dofs()
        self._compiled_kernel = self._build_kernel() if forces == "compiled" else None

    def run(self, speed, initial_state, duration, *, steer=None, motion: bool = False, **options):
        """:meth:`Engine.run`; a steer input or the motion needs ``forces="plugin"`` (said here, as
        the base class cannot say why)."""
        if (steer is not None or motion) and not self.lateral:
            raise ValueError(
                f"the mujoco engine takes a steer input and gives the motion with forces='plugin' only, "
                f"not with forces={self.forces!r} (its callback has no steer input)"
            )
        return super().run(speed, initial_state, duration, steer=steer, motion=motion, **options)

    def plugin_attributes(self, speed_mps: float, *, steer: bool = False) -> dict[str, str]:
        """The ``combistab.tyres`` instance's attributes for this vehicle at ``speed_mps``: its
        wheels, the steered ones flagged (the wheels of the towing unit's
        :attr:`~combistab.scenarios.Vehicle.steered_axles`); ``steer``: the model carries a steer
        table."""
        steered_axles = set(self.vehicle.steered_axles)
        wheels = [
            PluginWheel(
                body=self.vehicle.units[w.unit_index].name,
                law=w.tyre_model,
                x_m=w.x_m,
                y_m=w.y_m,
                load_N=w.load_N,
                cornering_stiffness_N_per_rad=w.cornering_stiffness_N_per_rad,
                mu=w.mu,
                steered=w.unit_index == 0 and w.axle_index in steered_axles,
            )
            for w in lumped_wheels(self.vehicle)
        ]
        return plugin_config(wheels, speed_mps, self.baumgarte_per_s, steer=steer)

    def lateral_model(self, steer) -> mujoco.MjModel:
        """The model a run with ``steer`` steps: the engine's own for None (straight ahead), else
        one compiled with the steer table (a fresh model per call: runs may go on in parallel)."""
        if steer is None:
            return self.model
        # The table's checks in Python first (a SteerInput made directly skips them), for the
        # message; the plugin's init checks it again.
        steer = SteerInput.from_knots(steer.name, steer.step_s, steer.angles_rad, steer.rates_rad_per_s)
        plugin = self.plugin_attributes(1.0, steer=True)
        text = vehicle_mjcf(self.vehicle, step_s=self.step_s, plugin=plugin, steer=steer)
        return mujoco.MjModel.from_xml_string(text)

    def initial_qpos_qvel(self, speed: float, state) -> tuple[list[float], list[float]]:
        """(qpos, qvel) of the common ``state`` at x = y = psi = 0 (see :meth:`_set_state`)."""
        n = self._n_angles
        state = [float(value) for value in state]
        return [0.0, 0.0, 0.0, *state[:n]], [speed, state[n], state[n + 1], *state[n + 2 :]]

    def _hinge_dofs(self) -> list[tuple[int, int]]:
        """Per unit, (dof index, joint id) of its hinge: psi for unit 0, phi_i for unit i.

        The callback maps the tyre forces to generalized forces by virtual work on the planar
        chain, which holds for this model's joints only: slides x, y along the world axes (dofs
        0, 1) and hinges about z; checked here against the compiled model.
        """
        model = self.model
        names = ["psi", *(f"phi_{i}" for i in range(1, len(self.vehicle.units)))]
        joints = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name) for name in names]
        slides = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name) for name in ("x", "y")]
        slide, hinge = mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_HINGE
        expected = [(slides[0], slide, (1, 0, 0)), (slides[1], slide, (0, 1, 0))]
        expected += [(joint, hinge, (0, 0, 1)) for joint in joints]
        for joint, kind, axis in expected:
            if model.jnt_type[joint] != kind or tuple(model.jnt_axis[joint]) != axis:
                raise RuntimeError(f"joint {joint} is not the planar chain's (a bug of this engine)")
        if [int(model.jnt_dofadr[j]) for j in slides] != [0, 1]:
            raise RuntimeError("the slides are not dofs 0 and 1 (a bug of this engine)")
        return [(int(model.jnt_dofadr[joint]), joint) for joint in joints]

    def _control(self, data: mujoco.MjData, probe: _Probe) -> Callable[[mujoco.MjModel, mujoco.MjData], None]:
        """The ``mjcb_control`` function for ``data``: tyre and drive forces into qfrc_passive."""
        if self.forces == "plugin":
            # Its model carries the plugin: a callback on top would apply the forces twice.
            raise RuntimeError("the plugin engine's model has its forces inside; it takes no callback")
        model, nv = self.model, self.model.nv
        solve_m, zero = mujoco.mj_solveM, mujoco.mju_zero
        dot, add_to_scaled = mujoco.mju_dot, mujoco.mju_addToScl
        isfinite = math.isfinite
        qfrc = data.qfrc_passive
        rhs, solution = np.zeros((2, nv)), np.zeros((2, nv))
        constraint_row, free_force = rhs  # g and f - c
        inverse_constraint, inverse_free = solution  # M^-1 g and M^-1 (f - c)
        tyre_forces = (
            self._compiled_tyre_forces(data, probe, rhs)
            if self.forces == "compiled"
            else self._python_tyre_forces(data, probe, rhs)
        )

        def control(m, d):
            probe.calls += 1
            try:
                r0, v0 = tyre_forces()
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

    def _compiled_tyre_forces(
        self, data: mujoco.MjData, probe: _Probe, rhs: np.ndarray
    ) -> Callable[[], tuple[float, float]]:
        """() -> (r0, v0): the compiled kernel (:func:`tyre_kernel_source`) on ``data``.

        It writes the tyre forces' generalized forces f over qfrc_passive, each wheel's tan(slip)
        and force into ``probe``, and g and f - c into ``rhs`` (2, nv); raises _OutOfRange for a
        wheel that does not roll forward.
        """
        kernel = self._compiled_kernel
        root_com = data.subtree_com[int(self.model.body_rootid[self._body_ids[0]])]
        unit0 = np.zeros(2)
        arrays = (data.cvel, data.xmat, data.xpos, data.xanchor, root_com, data.qfrc_bias)
        arrays += (data.qfrc_passive, rhs, probe.tan_slip, probe.tyre_force, unit0)
        if not all(a.flags.c_contiguous and a.dtype == np.float64 for a in arrays):
            raise RuntimeError("a buffer of the compiled tyre forces is not contiguous float64 (a bug)")
        pointers = [a.ctypes.data for a in arrays]

        def tyre_forces() -> tuple[float, float]:
            code = kernel(*pointers)
            if code:
                raise _OutOfRange(ROLLING_BACK if code == 1 else NON_FINITE)
            return unit0[0], unit0[1]

        return tyre_forces

    def _python_tyre_forces(
        self, data: mujoco.MjData, probe: _Probe, rhs: np.ndarray
    ) -> Callable[[], tuple[float, float]]:
        """() -> (r0, v0): the tyre forces in Python on ``data``, as the compiled kernel computes
        them (the reference for it, and the fallback without a C compiler); g from
        ``mj_applyFT`` (a unit force along unit 0's x axis at its origin p0)."""
        model = self.model
        qfrc, xmat, xpos, xanchor, cvel = data.qfrc_passive, data.xmat, data.xpos, data.xanchor, data.cvel
        apply_ft, zero, sub = mujoco.mj_applyFT, mujoco.mju_zero, mujoco.mju_sub
        body0, origin0, bias = self._body_ids[0], data.xpos[self._body_ids[0]], data.qfrc_bias
        x_axis0 = data.xmat[body0].reshape(3, 3)[:, 0]  # unit 0's x axis (world), a view
        unit_force, no_torque = np.zeros(3), np.zeros(3)
        constraint_row, free_force = rhs
        # Per unit, the last first: body id, its wheels (index, x, y, lateral force), and its
        # hinge's dof and joint id (see _hinge_dofs).
        units = []
        for i, (body, (dof, joint)) in enumerate(zip(self._body_ids, self._hinges, strict=True)):
            wheels = [(k, x, y, law) for k, unit, x, y, law in self._wheels if unit == i]
            units.append((body, wheels, dof, joint))
        units.reverse()
        root_com = data.subtree_com[int(self.model.body_rootid[self._body_ids[0]])]
        generalized = [0.0] * self.model.nv  # f, the tyre forces' generalized forces
        tan_slip, tyre_force = probe.tan_slip, probe.tyre_force

        def tyre_forces() -> tuple[float, float]:
            rot, position, anchor = xmat.tolist(), xpos.tolist(), xanchor.tolist()
            velocities = cvel.tolist()
            cx, cy, _ = root_com.tolist()
            # The subtree's tyre force (world x, y) and its moment about the world origin.
            force_x = force_y = torque = 0.0
            for body, wheels, dof, joint in units:
                # Its origin p's velocity from cvel (at the root's subtree com c, world axes):
                # lin + r k x (p - c), then along its x and y axes (the columns of xmat).
                _, _, r, lin_x, lin_y, _ = velocities[body]
                px, py, _ = position[body]
                vx, vy = lin_x - r * (py - cy), lin_y + r * (px - cx)
                xx, yx, _, xy, yy, _, _, _, _ = rot[body]
                u, v = xx * vx + xy * vy, yx * vx + yy * vy
                lateral = moment = 0.0
                for k, x, y, law in wheels:
                    longitudinal = u - r * y
                    if not longitudinal > 0.0:
                        raise _OutOfRange(ROLLING_BACK if longitudinal <= 0.0 else NON_FINITE)
                    t = (v + r * x) / longitudinal
                    s = law(t)
                    tan_slip[k], tyre_force[k] = t, s
                    lateral += s
                    moment += x * s
                # Its wheels' force, along its y axis at its origin p, and moment about p.
                fx, fy = lateral * yx, lateral * yy
                force_x, force_y = force_x + fx, force_y + fy
                torque += moment + px * fy - py * fx
                ax, ay, _ = anchor[joint]
                generalized[dof] = torque - (ax * force_y - ay * force_x)
            generalized[0], generalized[1] = force_x, force_y
            qfrc[:] = generalized
            unit_force[:] = x_axis0
            zero(constraint_row)
            apply_ft(model, data, unit_force, no_torque, origin0, body0, constraint_row)
            sub(free_force, qfrc, bias)
            return r, v  # the last unit of the loop is unit 0

        return tyre_forces

    def _build_kernel(self):
        """The compiled tyre forces: a ctypes function of 11 buffer addresses -> status.

        Kept as ``$COMBISTAB_CACHE/mujoco/tyres-<hash of its source>.so`` (else under
        ``~/.cache/combistab``; :func:`combistab.derive.cached_shared_library`), so engines of the
        same vehicle compile it once.
        """
        try:
            library = cached_shared_library(
                tyre_kernel_source(self), default_cache_dir().parent / "mujoco", "tyres"
            )
        except CompilationError as error:
            raise CompilationError(f"{error}; the mujoco engine runs without it as forces='python'") from None
        function = ctypes.CDLL(str(library)).tyre_forces
        function.restype, function.argtypes = ctypes.c_int, [ctypes.c_void_p] * 11
        return function

    def _set_state(self, data: mujoco.MjData, speed: float, state) -> None:
        """Write the common ``state`` (n_states,) into qpos, qvel at x = y = psi = 0 [m, rad].

        The motion does not depend on the heading, so every run and output starts from psi = 0,
        where (x', y') = (V, v).
        """
        data.qpos[:], data.qvel[:] = self.initial_qpos_qvel(speed, state)

    @staticmethod
    def _common_state(qpos: list[float], qvel: list[float]) -> list[float]:
        """The common state (phi, v, r, dphi) from qpos, qvel, with v = e_y . p0'."""
        psi = qpos[2]
        lateral = -math.sin(psi) * qvel[0] + math.cos(psi) * qvel[1]
        return [*qpos[3:], lateral, qvel[2], *qvel[3:]]

    def _run_impl(self, speed, initial_state, duration, sample_times, budget_s):
        if self.forces == "plugin":
            return self._run_many_impl([speed], [initial_state], duration, sample_times, budget_s)[0]
        return self._run_callback(speed, initial_state, duration, sample_times, budget_s)

    def _run_many_impl(self, speeds, initial_states, duration, sample_times, budget_s):
        """The cases as one ``mujoco.rollout`` batch on all cores (:mod:`._mujoco_rollout`)."""
        return [raw for raw, _ in self._rollout(self.model, speeds, initial_states, sample_times, budget_s)]

    def _rollout(
        self, model, speeds, initial_states, sample_times, budget_s
    ) -> list[tuple[tuple, RolloutRun]]:
        """Per case, (the ``_run_impl`` return tuple, its :class:`RolloutRun`) of ``model`` (the
        engine's, or a :meth:`lateral_model`) by one ``mujoco.rollout`` batch."""
        data = mujoco.MjData(model)
        cases = np.array(
            [
                initial_full_state(model, data, *self.initial_qpos_qvel(v, x), v)
                for v, x in zip(speeds, initial_states, strict=True)
            ]
        )
        runs = rollout_runs(model, cases, sample_times, self.step_s, budget_s, n_angles=self._n_angles)
        results = []
        for x, run in zip(initial_states, runs, strict=True):
            states = self._common_states(run.qpos, run.qvel)
            states[0] = x  # the initial state exactly as given
            results.append(((run.t, states, run.status, run.message, run.cost), run))
        return results

    def _run_lateral_impl(self, speed, initial_state, duration, sample_times, budget_s, steer):
        """:meth:`_run_impl` of :meth:`lateral_model` (the same rollout path), recording what
        ``_outputs`` and ``_motion`` need under the returned states array."""
        model = self.lateral_model(steer)
        ((raw, run),) = self._rollout(model, [speed], [initial_state], sample_times, budget_s)
        states = raw[1]
        for key in [k for k, (ref, _) in self._lateral_runs.items() if ref() is None]:
            self._lateral_runs.pop(key, None)
        self._lateral_runs[id(states)] = (weakref.ref(states), _LateralRun(model, run, steer))
        return raw

    def _lateral_run(self, states: np.ndarray, *, keep: bool = True) -> _LateralRun | None:
        """The record of the lateral run that returned ``states`` (that very array), else None;
        ``keep=False`` drops it."""
        entry = self._lateral_runs.get(id(states))
        if entry is None or entry[0]() is not states:
            return None
        if not keep:
            self._lateral_runs.pop(id(states), None)
        return entry[1]

    def _common_states(self, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """(n_t, n_states) common states from qpos (n_t, nq), qvel (n_t, nv); v = e_y . p0'."""
        psi = qpos[:, 2]
        lateral = -np.sin(psi) * qvel[:, 0] + np.cos(psi) * qvel[:, 1]
        return np.column_stack([qpos[:, 3:], lateral, qvel[:, 2], qvel[:, 3:]])

    def _run_callback(self, speed, initial_state, duration, sample_times, budget_s):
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
        if self.forces == "plugin":
            record = self._lateral_run(states)
            if record is None:
                return self._plugin_outputs(speed, states)
            return self._plugin_outputs(speed, states, record.model, record.run.t)
        return self._callback_outputs(speed, states)

    def _plugin_outputs(self, speed: float, states: np.ndarray, model=None, times=None):
        """Slip angles [rad], tyre forces [N] and drive force [N] as the plugin computes them.

        Each state is set at psi = 0 with u0 = V and the plugin's speed correction zero, and
        ``mj_forward`` runs; the plugin state holds the evaluation's tan(slip), forces and drive
        force. ``model`` (default the engine's) and ``times`` (n_t,) [s]: a lateral run's model
        and sample times, so that its steered wheels' slip is alpha - delta(t). Rows from a state
        outside the model's range on are NaN. Shapes as the callback's.
        """
        model = self.model if model is None else model
        n_tyres = len(self._wheels)
        slips, forces = np.zeros((len(states), n_tyres)), np.zeros((len(states), n_tyres))
        drive = np.zeros(len(states))
        data = mujoco.MjData(model)
        first = len(STATE_FIELDS)
        trouble, drive_at = STATE_FIELDS.index("trouble"), STATE_FIELDS.index("drive")
        for j, state in enumerate(states):
            mujoco.mj_resetData(model, data)
            self._set_state(data, speed, state)
            data.plugin_state[STATE_FIELDS.index("speed")] = speed
            if times is not None:
                data.time = times[j]
            mujoco.mj_forward(model, data)
            plugin = data.plugin_state
            if plugin[trouble] != 0:
                slips[j:], forces[j:], drive[j:] = np.nan, np.nan, np.nan
                break
            slips[j] = plugin[first : first + n_tyres]
            forces[j] = plugin[first + n_tyres : first + 2 * n_tyres]
            drive[j] = plugin[drive_at]
        return np.arctan(slips), forces, drive

    def _callback_outputs(self, speed: float, states: np.ndarray):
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

    def _motion(self, speed: float, times: np.ndarray, states: np.ndarray, steer) -> Motion:
        """The :class:`Motion` from MuJoCo's bodies at the lateral run's samples.

        Each sample's qpos, qvel (x, y, psi as integrated from the origin) is set with its time,
        the plugin's speed V and no speed correction (u0' = 0 exactly), then ``mj_forward`` (the
        plugin's tyre and drive forces at delta(t)) and ``mj_rnePostConstraint`` (the bodies'
        accelerations). Poses: ``xipos`` (x, y) and the heading atan2 of ``xmat``'s first column,
        continued from psi (unit 0) and from the unit ahead (the others; |phi| < 90 degrees);
        accelerations: ``mj_objectAcceleration`` at the mass centre (mjOBJ_BODY) along the unit's
        y axis, and at the axle centre (x_m, 0) that at the body's origin (mjOBJ_XBODY) plus the
        yaw acceleration times x_m (the point's y acceleration relative to the origin: the
        centripetal part -r^2 x_m lies along x). Rows from a state outside the model's range on
        are NaN.
        """
        record = self._lateral_run(states, keep=False)
        if record is None:
            raise RuntimeError("_motion needs the states of this engine's lateral run (a bug of the caller)")
        model, run = record.model, record.run
        units = self.vehicle.units
        n_t, n_units = len(times), len(units)
        axles = [(i, axle.x_m) for i, unit in enumerate(units) for axle in unit.axles]
        headings = np.full((n_t, n_units), np.nan)
        poses = np.full((n_t, n_units, 3), np.nan)
        cm_lateral = np.full((n_t, n_units), np.nan)
        axle_lateral = np.full((n_t, len(axles)), np.nan)
        data, acceleration = mujoco.MjData(model), np.zeros(6)
        speed_at, trouble = STATE_FIELDS.index("speed"), STATE_FIELDS.index("trouble")
        bodies = self._body_ids
        origin_lateral, yaw_acceleration = np.zeros(n_units), np.zeros(n_units)
        for j in range(n_t):
            mujoco.mj_resetData(model, data)
            data.qpos[:], data.qvel[:] = run.qpos[j], run.qvel[j]
            data.time = times[j]
            data.plugin_state[speed_at] = speed
            mujoco.mj_forward(model, data)
            if data.plugin_state[trouble] != 0:
                break
            mujoco.mj_rnePostConstraint(model, data)
            for i, body in enumerate(bodies):
                rotation = data.xmat[body]  # row-major: column j is (R[j], R[3 + j], R[6 + j])
                headings[j, i] = math.atan2(rotation[3], rotation[0])
                poses[j, i, :2] = data.xipos[body, :2]
                mujoco.mj_objectAcceleration(model, data, _BODY, body, acceleration, 0)
                cm_lateral[j, i] = acceleration[3:] @ rotation[1::3]
                mujoco.mj_objectAcceleration(model, data, _XBODY, body, acceleration, 0)
                origin_lateral[i], yaw_acceleration[i] = acceleration[3:] @ rotation[1::3], acceleration[2]
            for a, (i, x_m) in enumerate(axles):
                axle_lateral[j, a] = origin_lateral[i] + yaw_acceleration[i] * x_m
        # Headings continued: unit 0's from its joint psi, each other's from the unit ahead.
        previous = run.qpos[:n_t, 2]
        for i in range(n_units):
            poses[:, i, 2] = previous + _wrapped(headings[:, i] - previous)
            previous = poses[:, i, 2]
        angles = np.zeros(n_t) if steer is None else np.asarray(steer.angle(times), dtype=float).reshape(n_t)
        return Motion(
            poses=poses,
            cm_lateral_acceleration=cm_lateral,
            axle_lateral_acceleration=axle_lateral,
            steer_angle=angles,
        )


def _wrapped(angles: np.ndarray) -> np.ndarray:
    """``angles`` [rad] into [-pi, pi)."""
    return (angles + np.pi) % (2 * np.pi) - np.pi
