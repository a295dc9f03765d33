"""The Exudyn engine: the chain as planar rigid bodies, pin joints and a nonholonomic speed constraint.

The model is built from the vehicle file and the tyre plug-in alone (never from ``derive/``), so that
its agreement with ``native`` is a cross-check of both. It is built once per engine; a run only sets
initial values. The choices:

1. Bodies. One ``NodeRigidBody2D`` + ``ObjectRigidBody2D`` per unit, the node at the unit's mass
   centre, its pose (X, Y, psi) in ``initialCoordinates`` with zero ``referenceCoordinates``, so
   that the user functions see absolute coordinates. Unit 0 starts at the origin heading along X.
2. Hitches. Unit i's front hitch (its frame origin, x = -cm_x_m from its mass centre) and unit
   i-1's rear hitch (x = rear_hitch_x_m in unit i-1's frame) are two ``MarkerBodyPosition`` joined
   by an ``ObjectJointRevolute2D`` (position level, index 3: the hitch stays closed to round-off).
3. Tyres. Wheel w on unit i at (a, b) from the mass centre (a = x_m - cm_x_m, b = y_m) moves, in
   its unit's frame, at u_x = cos(psi) X' + sin(psi) Y' - b psi', u_y = -sin(psi) X' + cos(psi) Y'
   + a psi'; its lateral force S = plug-in(u_y / u_x, Q, C, mu) along the unit's y axis is the
   generalized force S (-sin psi, cos psi, a) on the unit's node. Each unit's wheels are one
   zero-mass ``ObjectGenericODE2`` on its node (tyre forces depend on their own unit only), whose
   force user function is *symbolic* (``exu.symbolic``, evaluated in C++) or, with
   ``tyre_function="python"``, its Python twin (for debugging; about 4x slower per run).
4. Forward speed. ``ObjectConnectorCoordinateVector`` between a ground node and unit 0's node at
   velocity level, with Python constraint and Jacobian user functions
   g = m (cos(psi) X' + sin(psi) Y' - V), dg/dq' = m (cos psi, sin psi, 0), m the chain's mass (so
   that Newton's absolute tolerance means ~1e-13 m/s on this row, as it means ~1e-8 N on the force
   rows). Its multiplier lambda (``SensorObject``, ``Force``) gives the drive force D = -m lambda
   along unit 0's x axis at its mass centre.
5. Integrator. ``GeneralizedAlpha`` at a constant step (``step_s`` is an upper bound, reduced to
   divide the sample step, so that the sensors write exactly at the sample times), modified Newton
   (Jacobian reused across steps; ~3.5 iterations per step). Its error is a phase error of the
   oscillation, second order in h and growing with the simulated time: at h = 5 ms the
   articulation angle stays within 4e-4 of its amplitude of ``native`` over 60 s (5e-6 rad for
   0.01 rad), at h = 10 ms within 1.4e-3 (over the issue's 1e-5 rad), hence the default 5 ms
   (0.35 s per 60 s simulated on the default vehicle, against 0.19 s at 10 ms). The spectral
   radius 0.8 (not Exudyn's 0.9): the index-3 multipliers, hence the drive force, carry a startup
   transient decaying as rho^n and a slow oscillation, 2.5x smaller than at 0.9, for 5 % more
   articulation error (at 1.0 the drive force is useless: its error grows to 1e3 N).
6. Divergence and budget. A post-step user function checks, after every step, the articulation
   angles (|phi_i| < JACKKNIFE_RAD), every wheel's u_x (> 0), finiteness and the wall clock, and
   stops the run (returns False) with the reason and the time; a Newton failure is a divergence if
   the state where it stopped fails the same checks, else ``Status.FAILED``.
7. Interrupts. Exudyn turns an exception raised in a user function (a Ctrl-C arrives as
   ``KeyboardInterrupt`` inside one) into a solver failure. While a run is in progress (in the
   main thread) the engine's own SIGINT handler only records the interrupt, the post-step check
   then stops the run, and after Exudyn returns the previous handler is restored and the
   interrupt re-raised (:func:`_interrupt_guard`): an interrupted run is never a result.
8. Steer input (lateral runs, ``run(..., steer=...)``). The steered wheels (unit 0's
   ``vehicle.steered_axles``) get tan(alpha - delta) = (u_y - u_x tan d) / (u_x + u_y tan d) in
   place of u_y / u_x, the force still along the unit's y axis (as the SteerInput module
   states). Unit 0's tyre object has two force functions, built once: the straight one,
   attached between runs (a run without steer is the same computation as before steer existed),
   and the steered one, attached for a steered run only and detached in a ``finally``. The
   symbolic steered function evaluates delta at its own t as the SteerInput's Hermite cubic of
   one knot interval, c0 + s (c1 + s (c2 + s c3)) with s = t / h - k, whose h, k and c are named
   ``exu.symbolic.Real`` values (an expression reads them when evaluated), set by a Python
   pre-step function to the interval holding the step's end time (GeneralizedAlpha evaluates
   every force of a step there: measured), and zeroed after the run (:class:`_SteerCubic`); a
   whole table is not an option (a named symbolic vector of 8+ entries corrupts memory, below).
   The tyre law stays in C++: 20 s after a 0.01 rad pulse take 0.26 s (3.6 Newton iterations
   per step), against 0.23 s unsteered from phi_1 = 0.01 (3.5 per step; from rest 0.13 s, one
   per step), ~13 % more per iteration for the pre-step call and the longer tree; the Python
   tyre function takes 2.0 s. The Python twin evaluates ``steer.angle(t)`` directly (an
   independent check of the cubic: the two runs agree to 3e-12).
9. Motion (``run(..., motion=True)``). Poses are the nodes' recorded coordinates; lateral
   accelerations a_y = -sin(psi) X'' + cos(psi) Y'' + a psi'' (a the point's distance ahead of
   the mass centre) come from the nodes' ``Coordinates_tt`` sensors: GeneralizedAlpha's
   accelerations, which satisfy the equations of motion at the sample (no differences). The
   derivative of the recorded velocities differs from them by (7 rho^2 - 10 rho + 7) /
   (12 (1 + rho)^2) h^2 a'' (0.0895 h^2 a'' at rho = 0.8, from the integrator's velocity update;
   measured to 4 digits), that of the coordinates from the velocities by (rho^2 - rho + 1) /
   (3 (1 + rho)^2) h^2 v'' (tests/test_engines_exudyn_lateral.py checks both). The steered
   wheels' ``slip_angle`` outputs are alpha - delta: the recording keeps the run's delta at the
   samples (``ExudynRecording.steer_angle``, zeros without steer), which
   :meth:`ExudynEngine._outputs` applies (its signature has no steer).

Pitfalls of Exudyn 1.13.6 found while building it:

- A named ``exu.symbolic.Vector`` of 8 or more entries corrupts memory (abort or segfault on
  indexing), hence one tyre object per unit (3 coordinates) rather than one over all nodes.
- A symbolic expression tree has no common subexpressions: every reference re-evaluates its
  subtree. Each wheel's force therefore appears once, as ``S * Vector([-sin, cos, a])`` summed as
  symbolic vectors (its evaluation 2.4x faster than indexing S in three components).
- Wrapping a symbolic vector *expression* in ``exu.symbolic.Vector(...)`` copies its value (a
  constant, silently); ``math`` functions applied to an ``exu.symbolic.Real`` return floats
  (silently), so the plug-in, which picks ``math`` for non-SymPy arguments, cannot be called on
  symbolic arguments: its SymPy form is translated instead (:func:`_symbolic_tyre_law`).
- Symbolic user functions cannot take ``bool`` arguments nor return matrices: the speed
  constraint's functions stay in Python (with the post-step check, ~1/4 of a run, profiled).
- Newton's default absolute tolerance (1e-10) is below the residual's round-off once a motion has
  decayed (~4e-10 at 100 m coordinates): the run then fails; 1e-8 with the scaled speed row works.
- With ``adaptiveStep`` (the default) a Newton failure shrinks the step and the sensors leave the
  sample grid.
"""

from __future__ import annotations

import contextlib
import math
import signal
import threading
import time
from dataclasses import dataclass, field
from operator import add, itemgetter, mul, sub

import numpy as np
from combistab.scenarios import SteerInput, lumped_wheels

from ._engine import JACKKNIFE, JACKKNIFE_RAD, ROLLING_BACK, Engine, Motion, Status
from ._tyre import tyre_model

TYRE_FUNCTIONS = ("symbolic", "python")
"""The two implementations of the tyre force user function (see the module docstring, 3)."""


@dataclass(frozen=True)
class _Wheel:
    """One lumped wheel as the tyre function needs it: node index, position, tyre law parameters.

    ``a``, ``b`` [m] are measured from the unit's mass centre along its x and y axes.
    """

    node: int
    a: float
    b: float
    load_N: float
    cornering_stiffness_N_per_rad: float
    mu: float
    model: str
    steered: bool = False


@dataclass(frozen=True)
class ExudynRecording:
    """What Exudyn's sensors recorded in the last run, at the sample times.

    t : (n_t,) [s]; coordinates, velocities, accelerations : (n_t, n_units, 3) absolute (X [m],
    Y [m], psi [rad]) of each unit's mass centre and their first and second time derivatives (the
    accelerations are GeneralizedAlpha's ODE2 accelerations, which satisfy the equations of motion
    at the sample, not differences); drive_force : (n_t,) [N] from the speed constraint's
    multiplier (``SensorObject``, ``Force``); hitches : (n_t, n_units - 1, 2, 2) the global (X, Y)
    [m] of each hitch's marker on the front unit ([..., 0, :]) and on the rear unit ([..., 1, :]);
    steer_angle : (n_t,) [rad] delta at the samples (zeros for a run without steer).
    """

    t: np.ndarray
    coordinates: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    drive_force: np.ndarray
    hitches: np.ndarray
    steer_angle: np.ndarray


@dataclass
class _RunControl:
    """Per-run values the user functions read: speed, steer input (None: straight ahead; set only
    while a run is in progress), deadline, and why the run stopped."""

    speed: float = 0.0
    steer: SteerInput | None = None
    deadline: float = math.inf
    budget_s: float = math.inf
    stop_status: Status | None = None
    stop_message: str = ""
    interrupted: bool = False


@contextlib.contextmanager
def _interrupt_guard(control: _RunControl):
    """Record a SIGINT in ``control.interrupted`` instead of raising it inside Exudyn.

    Installed only in the main thread (the only one Python delivers signals to) and only if
    SIGINT is handled from Python and not ignored; the previous handler is restored on exit, and
    an interrupt received meanwhile is handed to it (the default handler raises
    ``KeyboardInterrupt``).
    """
    control.interrupted = False
    previous = signal.getsignal(signal.SIGINT)
    if threading.current_thread() is not threading.main_thread() or previous in (signal.SIG_IGN, None):
        yield
        return

    def record(signum, frame):
        control.interrupted = True

    signal.signal(signal.SIGINT, record)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if control.interrupted:
        if callable(previous):
            previous(signal.SIGINT, None)
        raise KeyboardInterrupt


class _SteerCubic:
    """delta(t) [rad] of the run in progress as the symbolic tyre function reads it (module docstring, 8).

    Named ``exu.symbolic.Real`` values, which an expression reads when it is evaluated (it does not
    copy them): the knot step h [s], the knot index k and the power-basis coefficients c0..c3 [rad]
    of the Hermite cubic on [k h, (k + 1) h], so that delta = c0 + s (c1 + s (c2 + s c3)) with
    s = t / h - k at the function's own t. All zero (delta = 0 exactly) between runs.
    """

    def __init__(self):
        esym = _symbolic_math()
        self.h = esym.Real("steer_h", 1.0)
        self.k = esym.Real("steer_k", 0.0)
        self.c = [esym.Real(f"steer_c{j}", 0.0) for j in range(4)]
        self._interval = None

    def expression(self, t):
        """delta at the symbolic time ``t`` (build it while recording)."""
        c0, c1, c2, c3 = self.c
        s = t / self.h - self.k
        return c0 + s * (c1 + s * (c2 + s * c3))

    def clear(self) -> None:
        """delta = 0 at every t (straight ahead)."""
        self.h.SetValue(1.0)
        self.k.SetValue(0.0)
        for c in self.c:
            c.SetValue(0.0)
        self._interval = None

    def pre_step_function(self, steer: SteerInput):
        """A pre-step user function that sets, before each step, the cubic of the knot interval
        holding the step's end time t (where GeneralizedAlpha evaluates the forces: measured),
        zero outside [0, duration]; call it at t = 0 too, for the initial accelerations."""
        h, n, duration = steer.step_s, len(steer.angles_rad), steer.duration_s
        coefficients = steer.cubic_coefficients().tolist()
        named, floor, straight = self.c, math.floor, [0.0] * 4
        self.h.SetValue(h)
        self._interval = None

        def pre_step(mbs, t):
            interval = min(max(floor(t / h), 0), n - 2) if 0.0 <= t <= duration else None
            if interval != self._interval:
                self._interval = interval
                self.k.SetValue(0.0 if interval is None else float(interval))
                values = straight if interval is None else coefficients[interval]
                for c, value in zip(named, values, strict=True):
                    c.SetValue(value)
            return True

        return pre_step


@dataclass
class _Model:
    """The Exudyn system and the handles a run needs (all owned by one engine)."""

    system_container: object
    mbs: object
    nodes: list
    tyre_functions: list
    steered_tyre_functions: list
    speed_constraint: object
    coordinate_sensors: list
    velocity_sensors: list
    acceleration_sensors: list
    multiplier_sensor: object
    hitch_sensors: list
    steer_cubic: _SteerCubic | None
    keep_alive: list = field(default_factory=list)


def _symbolic_math():
    import exudyn

    return exudyn.symbolic


def _symbolic_tyre_law(plugin, wheel: _Wheel):
    """The plug-in's lateral force of one wheel as a function of an ``exu.symbolic`` tan(slip).

    The plug-in is called once with a SymPy symbol (its documented SymPy path, so the law is the
    plug-in's own formula, not a copy), and the expression is translated by ``sympy.lambdify`` into
    calls of the ``exu.symbolic`` functions of the same names.
    """
    import sympy

    esym = _symbolic_math()
    tan_slip = sympy.Symbol("tan_slip")
    expression = plugin.lateral_force(tan_slip, wheel.load_N, wheel.cornering_stiffness_N_per_rad, wheel.mu)
    namespace = {
        name: getattr(esym, name)
        for name in (
            "atan",
            "sin",
            "cos",
            "tan",
            "asin",
            "acos",
            "sinh",
            "cosh",
            "tanh",
            "sqrt",
            "exp",
            "log",
        )
    }
    namespace |= {"abs": esym.abs, "sign": esym.sign, "pi": math.pi, "e": math.e}
    unknown = {f.func.__name__ for f in expression.atoms(sympy.Function)} - set(namespace)
    if unknown:
        raise TypeError(
            f"tyre model {plugin.name!r} uses {sorted(unknown)}, which have no exu.symbolic counterpart; "
            f"use tyre_function='python'"
        )
    return sympy.lambdify(tan_slip, expression, modules=[namespace])


def _float_tyre_law(plugin, wheel: _Wheel):
    """The plug-in's lateral force of one wheel as a function of a float tan(slip)."""
    load, stiffness, mu = wheel.load_N, wheel.cornering_stiffness_N_per_rad, wheel.mu
    return lambda tan_slip: plugin.lateral_force(tan_slip, load, stiffness, mu)


def _tan_slip(u_x, u_y, wheel: _Wheel, delta, tan):
    """tan of the wheel's slip angle: u_y / u_x, or for a steered wheel (``delta`` not None)
    tan(alpha - delta) = (u_y cos d - u_x sin d) / (u_x cos d + u_y sin d), evaluated as
    (u_y - u_x tan d) / (u_x + u_y tan d) (one function of d where a symbolic tree, which shares
    no subexpressions, would evaluate two twice; exactly u_y / u_x at d = 0).

    On floats, NumPy arrays or ``exu.symbolic`` expressions (``tan`` of the same kind).
    """
    if delta is None or not wheel.steered:
        return u_y / u_x
    tan_delta = tan(delta)
    return (u_y - u_x * tan_delta) / (u_x + u_y * tan_delta)


def _wheel_velocity(q, q_t, wheel: _Wheel, cos, sin):
    """(u_x, u_y, cos psi, sin psi) of a wheel, from its unit's (X, Y, psi) ``q`` and ``q_t``.

    u_x, u_y [m/s] are the wheel point's velocity along its unit's x and y axes.
    """
    c, s = cos(q[2]), sin(q[2])
    return c * q_t[0] + s * q_t[1] - wheel.b * q_t[2], c * q_t[1] - s * q_t[0] + wheel.a * q_t[2], c, s


def _symbolic_tyre_forces(q, q_t, wheels, laws, delta=None):
    """One unit's generalized tyre forces (F_X, F_Y, M_z) as an ``exu.symbolic`` vector expression.

    Each wheel's force S appears once, times its generalized direction (-sin psi, cos psi, a)
    (see the module docstring for why). ``delta``: the steer angle's expression (steered wheels).
    """
    esym = _symbolic_math()
    total = None
    for wheel, law in zip(wheels, laws, strict=True):
        u_x, u_y, c, s = _wheel_velocity(q, q_t, wheel, esym.cos, esym.sin)
        term = law(_tan_slip(u_x, u_y, wheel, delta, esym.tan)) * esym.Vector([-s, c, wheel.a])
        total = term if total is None else total + term
    return total


def _python_tyre_forces(q, q_t, wheels, laws, delta: float | None = None) -> list[float]:
    """One unit's generalized tyre forces [N, N, N m] as floats (the twin of the symbolic one);
    ``delta`` [rad] the steer angle of the steered wheels (None: straight ahead)."""
    out = [0.0, 0.0, 0.0]
    for wheel, law in zip(wheels, laws, strict=True):
        u_x, u_y, c, s = _wheel_velocity(q, q_t, wheel, math.cos, math.sin)
        force = law(_tan_slip(u_x, u_y, wheel, delta, math.tan))
        out[0] -= s * force
        out[1] += c * force
        out[2] += wheel.a * force
    return out


def _picker(indices: list[int]):
    """seq -> tuple of ``seq[i]`` for i in ``indices`` (``operator.itemgetter``, always a tuple)."""
    if len(indices) == 1:
        (index,) = indices
        return lambda seq: (seq[index],)
    return itemgetter(*indices) if indices else (lambda seq: ())


def _check_choice(name: str, value, valid) -> None:
    if value not in valid:
        raise ValueError(f"Invalid {name} {value!r}. Valid values: {list(valid)}")


def _check_positive(**values) -> None:
    for name, value in values.items():
        if not (isinstance(value, int | float) and not isinstance(value, bool) and value > 0):
            raise ValueError(f"{name} must be a number > 0, got {value!r}")


class ExudynEngine(Engine):
    """The chain in Exudyn (see the module docstring for the model and its choices).

    Parameters
    ----------
    vehicle : Vehicle
    step_s : float
        Largest time step [s] of the GeneralizedAlpha integrator; the step used is the largest
        that divides the run's sample step. The articulation-angle error is second order in it.
    spectral_radius : float
        GeneralizedAlpha's spectral radius at infinity, in [0, 1] (1: no numerical damping).
    tyre_function : {"symbolic", "python"}
        The tyre force user function: compiled ``exu.symbolic`` or its Python twin.
    newton_relative_tolerance, newton_absolute_tolerance : float
        Newton's tolerances on the residual: relative to the step's initial residual, and absolute
        (N on the force rows, kg m/s on the speed row); they bound the speed error (~1e-9 m/s).

    Lateral (``run(..., steer=SteerInput, motion=True)``): module docstring, 8 and 9.
    """

    name = "exudyn"
    lateral = True

    def __init__(
        self,
        vehicle,
        *,
        step_s: float = 5e-3,
        spectral_radius: float = 0.8,
        tyre_function: str = "symbolic",
        newton_relative_tolerance: float = 1e-10,
        newton_absolute_tolerance: float = 1e-8,
    ):
        super().__init__(vehicle)
        _check_positive(
            step_s=step_s,
            newton_relative_tolerance=newton_relative_tolerance,
            newton_absolute_tolerance=newton_absolute_tolerance,
        )
        if not (isinstance(spectral_radius, int | float) and 0.0 <= spectral_radius <= 1.0):
            raise ValueError(f"spectral_radius must be in [0, 1], got {spectral_radius!r}")
        _check_choice("tyre_function", tyre_function, TYRE_FUNCTIONS)
        self.step_s = float(step_s)
        self.spectral_radius = float(spectral_radius)
        self.tyre_function = tyre_function
        self.newton_relative_tolerance = float(newton_relative_tolerance)
        self.newton_absolute_tolerance = float(newton_absolute_tolerance)
        units = vehicle.units
        steered = set(vehicle.steered_axles)
        self._wheels = tuple(
            _Wheel(
                node=w.unit_index,
                a=w.x_m - units[w.unit_index].cm_x_m,
                b=w.y_m,
                load_N=w.load_N,
                cornering_stiffness_N_per_rad=w.cornering_stiffness_N_per_rad,
                mu=w.mu,
                model=w.tyre_model,
                steered=w.unit_index == 0 and w.axle_index in steered,
            )
            for w in lumped_wheels(vehicle)
        )
        self._control = _RunControl()
        # The speed constraint in momentum units (kg m/s), so that Newton's absolute tolerance on
        # the residual means ~1e-13 m/s there, as it means ~1e-8 N on the force rows.
        self._speed_constraint_scale = vehicle.mass_kg
        self._model = self._build()
        self.last_recording: ExudynRecording | None = None
        """Exudyn's recorded absolute kinematics of the last run (see :class:`ExudynRecording`)."""
        self._last_states: np.ndarray | None = None

    # -- building ---------------------------------------------------------------------------

    def _build(self) -> _Model:
        """The Exudyn system of the vehicle (built once; runs change only initial values)."""
        import exudyn as exu
        from exudyn.itemInterface import (
            MarkerBodyPosition,
            MarkerNodeCoordinates,
            NodePointGround,
            NodeRigidBody2D,
            ObjectConnectorCoordinateVector,
            ObjectGround,
            ObjectJointRevolute2D,
            ObjectRigidBody2D,
            SensorMarker,
            SensorNode,
            SensorObject,
        )

        units = self.vehicle.units
        system_container = exu.SystemContainer()
        mbs = system_container.AddSystem()
        mbs.AddObject(ObjectGround())
        ground_node = mbs.AddNode(NodePointGround())
        nodes, bodies = [], []
        for unit in units:
            node = mbs.AddNode(NodeRigidBody2D(referenceCoordinates=[0.0] * 3, initialCoordinates=[0.0] * 3))
            nodes.append(node)
            bodies.append(
                mbs.AddObject(
                    ObjectRigidBody2D(nodeNumber=node, mass=unit.mass_kg, inertia=unit.yaw_inertia_kg_m2)
                )
            )
        hitch_markers = []
        for i in range(1, len(units)):
            front, rear = units[i - 1], units[i]
            on_front = mbs.AddMarker(
                MarkerBodyPosition(
                    bodyNumber=bodies[i - 1], localPosition=[front.rear_hitch_x_m - front.cm_x_m, 0.0, 0.0]
                )
            )
            on_rear = mbs.AddMarker(
                MarkerBodyPosition(bodyNumber=bodies[i], localPosition=[-rear.cm_x_m, 0.0, 0.0])
            )
            mbs.AddObject(ObjectJointRevolute2D(markerNumbers=[on_front, on_rear]))
            hitch_markers.append((on_front, on_rear))

        steer_cubic = _SteerCubic() if self.tyre_function == "symbolic" else None
        tyre_functions, steered_tyre_functions, keep_alive = self._add_tyre_objects(mbs, nodes, steer_cubic)

        control = self._control
        cos, sin = math.cos, math.sin
        mass = self._speed_constraint_scale

        def speed_constraint(mbs, t, item, q, q_t, velocity_level):
            psi = q[2]
            return [mass * (cos(psi) * q_t[0] + sin(psi) * q_t[1] - control.speed)]

        def speed_constraint_jacobian(mbs, t, item, q, q_t, velocity_level):
            psi = q[2]
            return [[mass * cos(psi), mass * sin(psi), 0.0]]

        speed_constraint_object = mbs.AddObject(
            ObjectConnectorCoordinateVector(
                markerNumbers=[
                    mbs.AddMarker(MarkerNodeCoordinates(nodeNumber=ground_node)),
                    mbs.AddMarker(MarkerNodeCoordinates(nodeNumber=nodes[0])),
                ],
                # One equation: the scaling matrices only set the count (1 x 0 ground, 1 x 3 unit 0).
                scalingMarker0=np.zeros((1, 0)),
                scalingMarker1=np.zeros((1, 3)),
                velocityLevel=True,
                constraintUserFunction=speed_constraint,
                jacobianUserFunction=speed_constraint_jacobian,
            )
        )
        keep_alive += [speed_constraint, speed_constraint_jacobian]

        # Sensors keep their data in memory, written at the sample times (see _settings).
        variable, in_memory = exu.OutputVariableType, {"storeInternal": True, "writeToFile": False}
        coordinate_sensors, velocity_sensors, acceleration_sensors = (
            [mbs.AddSensor(SensorNode(nodeNumber=n, outputVariableType=kind, **in_memory)) for n in nodes]
            for kind in (variable.Coordinates, variable.Coordinates_t, variable.Coordinates_tt)
        )
        multiplier_sensor = mbs.AddSensor(
            SensorObject(objectNumber=speed_constraint_object, outputVariableType=variable.Force, **in_memory)
        )
        hitch_sensors = [
            [
                mbs.AddSensor(SensorMarker(markerNumber=m, outputVariableType=variable.Position, **in_memory))
                for m in pair
            ]
            for pair in hitch_markers
        ]
        mbs.Assemble()
        # The post-step check reads unit i's (X, Y, psi) at ODE2 coordinates 3i..3i+2.
        layout = [mbs.GetNodeODE2Index(n) for n in nodes]
        if layout != list(range(0, 3 * len(units), 3)):
            raise RuntimeError(f"unexpected ODE2 coordinate layout {layout} (a bug of this engine)")
        return _Model(
            system_container=system_container,
            mbs=mbs,
            nodes=nodes,
            tyre_functions=tyre_functions,
            steered_tyre_functions=steered_tyre_functions,
            speed_constraint=speed_constraint_object,
            coordinate_sensors=coordinate_sensors,
            velocity_sensors=velocity_sensors,
            acceleration_sensors=acceleration_sensors,
            multiplier_sensor=multiplier_sensor,
            hitch_sensors=hitch_sensors,
            steer_cubic=steer_cubic,
            keep_alive=keep_alive,
        )

    def _add_tyre_objects(self, mbs, nodes, steer_cubic: _SteerCubic | None) -> tuple[list, list, list]:
        """One zero-mass ``ObjectGenericODE2`` per unit with wheels, on that unit's node, whose force
        user function returns the unit's generalized tyre forces.

        Returns ([(unit index, object index, user function)], [(object index, straight function,
        steered function)] for the unit with steered wheels (module docstring, 8), what must be
        kept alive). The straight functions are attached.
        """
        from exudyn.itemInterface import ObjectGenericODE2

        objects, swaps, keep_alive = [], [], []
        for i, node in enumerate(nodes):
            wheels = [w for w in self._wheels if w.node == i]
            if not wheels:
                continue
            item = mbs.AddObject(
                ObjectGenericODE2(nodeNumbers=[node], massMatrix=np.zeros((3, 3)), forceVector=[0.0] * 3)
            )
            functions = []
            for steered in (True, False) if any(w.steered for w in wheels) else (False,):
                function, alive = (
                    self._python_tyre_function(wheels, self._control if steered else None)
                    if self.tyre_function == "python"
                    else self._symbolic_tyre_function(mbs, item, wheels, steer_cubic if steered else None)
                )
                functions.append(function)
                keep_alive += [function, *alive]
            # The straight function last (recording binds a symbolic function to its item).
            mbs.SetObjectParameter(item, "forceUserFunction", functions[-1])
            objects.append((i, item, functions[-1]))
            if len(functions) == 2:
                swaps.append((item, functions[1], functions[0]))
        return objects, swaps, keep_alive

    @staticmethod
    def _python_tyre_function(wheels, control: _RunControl | None):
        """(force user function, []) in Python: the plug-in on floats, one unit's wheels; with a
        ``control``, the steered wheels' delta is ``control.steer`` evaluated at the function's t
        (set while a steered run is in progress)."""
        laws = [_float_tyre_law(tyre_model(w.model), w) for w in wheels]
        if control is None:

            def tyre_forces(mbs, t, item, q, q_t):
                return _python_tyre_forces(q, q_t, wheels, laws)

            return tyre_forces, []

        def steered_tyre_forces(mbs, t, item, q, q_t):
            return _python_tyre_forces(q, q_t, wheels, laws, control.steer.angle(t))

        return steered_tyre_forces, []

    @staticmethod
    def _symbolic_tyre_function(mbs, item, wheels, steer_cubic: _SteerCubic | None):
        """(symbolic force user function, its recorded parts to keep alive) for one unit's wheels;
        with a ``steer_cubic``, the steered wheels' delta is its expression at the function's t."""
        esym = _symbolic_math()
        laws = [_symbolic_tyre_law(tyre_model(w.model), w) for w in wheels]
        # Sized arguments (the stock helper makes empty ones), recorded at a state where every
        # wheel rolls forward (u_x = 1 m/s), since recording evaluates as it goes.
        arguments = {
            "mbs": mbs,
            "t": esym.Real("t", 0.0),
            "itemNumber": esym.Real("itemNumber", 0),
            "q": esym.Vector("q", [0.0, 0.0, 0.0]),
            "q_t": esym.Vector("q_t", [1.0, 0.0, 0.0]),
        }
        recording = esym.GetRecording()
        esym.SetRecording(True)
        try:
            delta = None if steer_cubic is None else steer_cubic.expression(arguments["t"])
            forces = _symbolic_tyre_forces(arguments["q"], arguments["q_t"], wheels, laws, delta)
        finally:
            esym.SetRecording(recording)
        function = esym.UserFunction()
        function.SetUserFunctionFromDict(
            mbs,
            {
                "functionName": "tyre_forces",
                "argList": list(arguments.values()),
                "argTypeList": ["MainSystem", "Real", "Index", "StdVector", "StdVector"],
                "returnValue": forces,
                "returnType": "StdVector",
            },
            "forceUserFunction",
            item,
            "None",
        )
        return function, [forces, arguments, laws, delta]

    def generalized_tyre_forces(self, coordinates, velocities) -> np.ndarray:
        """The attached tyre user functions evaluated at absolute coordinates and velocities.

        ``coordinates``, ``velocities`` : (n_units, 3) as in :meth:`absolute_state`. Returns
        (n_units, 3): each unit's generalized tyre force (F_X [N], F_Y [N], M_z [N m]), zero for
        units without wheels. Evaluates Exudyn's objects (the symbolic or the Python function).
        """
        coordinates, velocities = np.asarray(coordinates, dtype=float), np.asarray(velocities, dtype=float)
        out = np.zeros((len(self.vehicle.units), 3))
        mbs = self._model.mbs
        for unit, item, function in self._model.tyre_functions:
            q, q_t = coordinates[unit].tolist(), velocities[unit].tolist()
            if self.tyre_function == "python":
                out[unit] = function(mbs, 0.0, int(item), q, q_t)
            else:
                out[unit] = function.Evaluate(mbs, 0.0, int(item), q, q_t)
        return out

    # -- state conversion -------------------------------------------------------------------

    def absolute_state(self, speed: float, state) -> tuple[np.ndarray, np.ndarray]:
        """Absolute poses and velocities of the units' mass centres for a common state.

        Unit 0's mass centre at the origin heading along X, moving at (speed, v); each coupled unit
        placed at its hitch by the articulation angles, with velocities consistent with the
        hitches. Returns coordinates and velocities, each of shape (n_units, 3): (X, Y, psi) [m,
        rad] and their time derivatives [m/s, rad/s].
        """
        units = self.vehicle.units
        n = len(units)
        state = np.asarray(state, dtype=float)
        phi, v, r, dphi = state[: n - 1], state[n - 1], state[n], state[n + 1 :]
        coordinates, velocities = np.zeros((n, 3)), np.zeros((n, 3))
        origin, origin_velocity = np.zeros(2), np.array([speed, v])
        heading, yaw_rate = 0.0, r
        for i, unit in enumerate(units):
            if i > 0:
                arm = units[i - 1].rear_hitch_x_m
                origin = origin + arm * np.array([math.cos(heading), math.sin(heading)])
                origin_velocity = origin_velocity + yaw_rate * arm * np.array(
                    [-math.sin(heading), math.cos(heading)]
                )
                heading, yaw_rate = heading + phi[i - 1], yaw_rate + dphi[i - 1]
            axis, normal = (
                np.array([math.cos(heading), math.sin(heading)]),
                np.array([-math.sin(heading), math.cos(heading)]),
            )
            coordinates[i] = [*(origin + unit.cm_x_m * axis), heading]
            velocities[i] = [*(origin_velocity + yaw_rate * unit.cm_x_m * normal), yaw_rate]
        return coordinates, velocities

    @staticmethod
    def common_state(coordinates: np.ndarray, velocities: np.ndarray) -> np.ndarray:
        """Common states (n_t, n_states) from absolute coordinates and velocities (n_t, n_units, 3)."""
        psi, psi_t = coordinates[:, :, 2], velocities[:, :, 2]
        heading = psi[:, 0]
        lateral = -np.sin(heading) * velocities[:, 0, 0] + np.cos(heading) * velocities[:, 0, 1]
        return np.column_stack([np.diff(psi, axis=1), lateral, psi_t[:, 0], np.diff(psi_t, axis=1)])

    def wheel_velocities(
        self, coordinates: np.ndarray, velocities: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(u_x, u_y), each (n_t, n_wheels) [m/s]: every wheel point's velocity in its unit's frame."""
        nodes = np.array([w.node for w in self._wheels])
        a, b = np.array([w.a for w in self._wheels]), np.array([w.b for w in self._wheels])
        psi = coordinates[:, nodes, 2]
        x_t, y_t, psi_t = (velocities[:, nodes, j] for j in range(3))
        c, s = np.cos(psi), np.sin(psi)
        return c * x_t + s * y_t - b * psi_t, c * y_t - s * x_t + a * psi_t

    # -- running ----------------------------------------------------------------------------

    def _step_for(self, sample_times: np.ndarray) -> tuple[float, int]:
        """(step [s], steps per sample): the largest step <= step_s that divides the sample step."""
        sample_step = (
            float(sample_times[1] - sample_times[0]) if len(sample_times) > 1 else float(sample_times[-1])
        )
        per_sample = max(1, math.ceil(sample_step / self.step_s - 1e-9))
        return sample_step / per_sample, per_sample

    def _post_step_function(self):
        """The check after each step (module docstring, 6); returns False to stop the run."""
        control = self._control
        system = self._model.mbs.systemData
        n_units = len(self.vehicle.units)
        articulations = [(3 * i - 1, 3 * i + 2) for i in range(1, n_units)]
        # Per unit with wheels: min over its wheels of u_x = u - b psi' is reached at the largest
        # b (psi' > 0) or the smallest (psi' < 0).
        rolling = [
            (
                3 * i,
                max(w.b for w in self._wheels if w.node == i),
                min(w.b for w in self._wheels if w.node == i),
            )
            for i in range(n_units)
            if any(w.node == i for w in self._wheels)
        ]
        cos, sin, clock, isfinite = math.cos, math.sin, time.perf_counter, math.isfinite
        # The fast test below reads these with C-level map/itemgetter (no Python loop per unit
        # and step: 8 % of a run on 8 units otherwise); the loops run only when it fails.
        wheeled = [k for k, _, _ in rolling]  # X's ODE2 index of each unit with wheels
        x_of, y_of, psi_of = (_picker([k + j for k in wheeled]) for j in range(3))
        b_maxes, b_mins = [b for _, b, _ in rolling], [b for _, _, b in rolling]

        def violation(q, q_t, t):
            """Stop for the first articulation or wheel out of range (NaN is out of range)."""
            for front, rear in articulations:
                articulation = q[rear] - q[front]
                if not abs(articulation) < JACKKNIFE_RAD:
                    what = JACKKNIFE
                    return self._stop(Status.DIVERGED, t, what if isfinite(articulation) else "")
            for k, b_max, b_min in rolling:
                psi, psi_t = q[k + 2], q_t[k + 2]
                slowest = cos(psi) * q_t[k] + sin(psi) * q_t[k + 1] - psi_t * (b_max if psi_t > 0 else b_min)
                if not slowest > 0.0:
                    what = ROLLING_BACK
                    return self._stop(Status.DIVERGED, t, what if isfinite(slowest) else "")
            return None

        def post_step(mbs, t):
            q = system.GetODE2Coordinates().tolist()
            q_t = system.GetODE2Coordinates_t().tolist()
            psi = q[2::3]
            articulation = list(map(sub, psi[1:], psi))
            # The same numbers as violation's: u - psi' b at the b that minimises it.
            headings, rates = psi_of(q), psi_of(q_t)
            along_x = map(mul, map(cos, headings), x_of(q_t))
            forward = map(add, along_x, map(mul, map(sin, headings), y_of(q_t)))
            reach = map(max, map(mul, rates, b_maxes), map(mul, rates, b_mins))
            slowest = list(map(sub, forward, reach))
            # Written so that NaN (and inf) fail the test too: then violation() says which.
            within = max(map(abs, articulation), default=0.0) < JACKKNIFE_RAD
            rolling_on = min(slowest, default=1.0) > 0.0
            if not (within and rolling_on and isfinite(sum(articulation) + sum(slowest))):
                stop = violation(q, q_t, t)
                if stop is not None:
                    return stop
            if clock() > control.deadline:
                return self._stop(Status.TIMEOUT, t, "")
            # Stops the run; _interrupt_guard re-raises the interrupt once Exudyn has returned.
            return not control.interrupted

        return post_step

    def _stop(self, status: Status, t: float, what: str) -> bool:
        """Record why the run stops (``what`` empty for a non-finite state); False stops Exudyn."""
        control = self._control
        if status is Status.TIMEOUT:
            message = (
                f"the wall-clock budget of {control.budget_s:g} s was spent at t = {t:.4f} s; "
                "raise budget_s to run longer"
            )
        else:
            message = f"diverged at t = {t:.4f} s: {what or 'the state became non-finite'}"
        control.stop_status, control.stop_message = status, message
        return False

    def _settings(self, end_time: float, n_steps: int, sample_step: float):
        import exudyn as exu

        settings = exu.SimulationSettings()
        integration = settings.timeIntegration
        integration.endTime = end_time
        integration.numberOfSteps = n_steps
        integration.verboseMode = 0
        # A constant step: a Newton failure ends the run (module docstring, 6) instead of
        # shrinking the step, so that every step lands on the sample grid.
        integration.adaptiveStep = False
        integration.generalizedAlpha.spectralRadius = self.spectral_radius
        integration.newton.relativeTolerance = self.newton_relative_tolerance
        integration.newton.absoluteTolerance = self.newton_absolute_tolerance
        settings.solution.file.write = False
        settings.solution.sensors.writePeriod = sample_step
        settings.show.statistics = False
        return settings

    def _run_impl(self, speed, initial_state, duration, sample_times, budget_s):
        return self._solve(speed, initial_state, sample_times, budget_s, None)

    def _run_lateral_impl(self, speed, initial_state, duration, sample_times, budget_s, steer):
        if steer is not None and not isinstance(steer, SteerInput):
            raise TypeError(f"steer must be a SteerInput or None, got {type(steer).__name__}")
        return self._solve(speed, initial_state, sample_times, budget_s, steer)

    def _solve(self, speed, initial_state, sample_times, budget_s, steer: SteerInput | None):
        """One run (module docstring, 5-8), straight ahead for ``steer`` None; the ``_run_impl`` tuple."""
        import exudyn as exu

        model, control = self._model, self._control
        mbs = model.mbs
        step, per_sample = self._step_for(sample_times)
        sample_step = step * per_sample
        n_steps = per_sample * (len(sample_times) - 1)
        coordinates, velocities = self.absolute_state(speed, initial_state)
        for node, pose, rate in zip(model.nodes, coordinates, velocities, strict=True):
            mbs.SetNodeParameter(node, "initialCoordinates", pose.tolist())
            mbs.SetNodeParameter(node, "initialVelocities", rate.tolist())
        control.speed = speed
        control.budget_s = budget_s
        control.stop_status, control.stop_message = None, ""
        control.deadline = time.perf_counter() + budget_s
        post_step = self._post_step_function()
        mbs.SetPostStepUserFunction(post_step)
        solver = exu.MainSolverImplicitSecondOrder()
        failure = ""
        try:
            self._steer_on(steer, float(sample_times[0]))
            with _interrupt_guard(control):
                mbs.Assemble()
                settings = self._settings(float(sample_times[-1]), n_steps, sample_step)
                succeeded = solver.SolveSystem(mbs, settings)
                if not succeeded and control.stop_status is None and not control.interrupted:
                    failure = solver.GetErrorString() or "the Exudyn solver did not succeed"
        except exu.ExudynError as error:
            failure = str(error).strip()
        finally:
            mbs.SetPostStepUserFunction(0)
            self._steer_off()
        if control.interrupted or "KeyboardInterrupt" in failure:
            # Raised in a user function before the guard was installed, or by a handler of the
            # caller's: an interrupt all the same, never a solver failure.
            raise KeyboardInterrupt
        if failure:
            # A Newton failure inside a step (e.g. a wheel's u_x passing zero) is a divergence if
            # the state where the solver stopped fails the post-step checks.
            post_step(mbs, float(solver.it.currentTime))
        cost = {
            "steps": max(0, int(solver.it.currentStepIndex) - 1),  # its count includes the initial step
            "newton_iterations": int(solver.it.newtonStepsCount),
            "jacobian_evaluations": int(solver.it.newtonJacobiCount),
            "step_s": step,
        }
        recording = self._recording(sample_times, steer)
        states = self.common_state(recording.coordinates, recording.velocities)
        self.last_recording, self._last_states = recording, states
        if control.stop_status is Status.DIVERGED:
            return recording.t, states, Status.DIVERGED, control.stop_message, cost
        if failure:
            return recording.t, states, Status.FAILED, f"the Exudyn solver failed: {failure}", cost
        if control.stop_status is Status.TIMEOUT:
            return recording.t, states, Status.TIMEOUT, control.stop_message, cost
        if len(recording.t) != len(sample_times):
            return recording.t, states, Status.FAILED, "the sensors missed sample times", cost
        return recording.t, states, Status.COMPLETED, "", cost

    def _steer_on(self, steer: SteerInput | None, start_time: float) -> None:
        """Attach the steered tyre function and its delta for a run with ``steer`` (module
        docstring, 8); nothing for None."""
        model = self._model
        if steer is None:
            return
        self._control.steer = steer
        for item, _, steered in model.steered_tyre_functions:
            model.mbs.SetObjectParameter(item, "forceUserFunction", steered)
        if model.steer_cubic is not None:
            pre_step = model.steer_cubic.pre_step_function(steer)
            pre_step(model.mbs, start_time)  # the initial accelerations are computed at the start
            model.mbs.SetPreStepUserFunction(pre_step)

    def _steer_off(self) -> None:
        """Back to straight ahead, whatever the run did: the next run must not be steered."""
        model = self._model
        model.mbs.SetPreStepUserFunction(0)
        for item, straight, _ in model.steered_tyre_functions:
            model.mbs.SetObjectParameter(item, "forceUserFunction", straight)
        self._control.steer = None
        if model.steer_cubic is not None:
            model.steer_cubic.clear()

    def _recording(self, sample_times: np.ndarray, steer: SteerInput | None) -> ExudynRecording:
        """The sensors' data of the run, on the sample times (rows past a stop are absent)."""
        model, mbs = self._model, self._model.mbs

        def stored(sensor):
            data = np.asarray(mbs.GetSensorStoredData(sensor), dtype=float)
            # A solver that failed before writing any sample leaves an empty (0, 0) array: no
            # rows, of the widest sensor's columns (time and 3 values).
            return data if data.ndim == 2 and len(data) else np.zeros((0, 4))

        coordinate_data = [stored(s) for s in model.coordinate_sensors]
        velocity_data = [stored(s) for s in model.velocity_sensors]
        acceleration_data = [stored(s) for s in model.acceleration_sensors]
        n_rows = min(len(d) for d in coordinate_data + velocity_data + acceleration_data)
        recorded_t = coordinate_data[0][:n_rows, 0]
        # Exudyn accumulates time as a sum of steps; match rows to the requested sample times.
        n_rows = min(n_rows, len(sample_times))
        if n_rows and np.max(np.abs(recorded_t[:n_rows] - sample_times[:n_rows])) > 1e-6 * max(
            1.0, sample_times[-1]
        ):
            raise RuntimeError("Exudyn's sensor times do not match the sample times (a bug of this engine)")

        def rows(data, columns):
            return np.stack([d[:n_rows, 1 : 1 + columns] for d in data], axis=1)

        hitch_data = [[stored(s) for s in pair] for pair in model.hitch_sensors]
        hitches = np.zeros((n_rows, len(hitch_data), 2, 2))
        for j, pair in enumerate(hitch_data):
            for side, data in enumerate(pair):
                hitches[:, j, side, :] = data[:n_rows, 1:3]
        t = np.array(sample_times[:n_rows], dtype=float)
        return ExudynRecording(
            t=t,
            coordinates=rows(coordinate_data, 3),
            velocities=rows(velocity_data, 3),
            accelerations=rows(acceleration_data, 3),
            drive_force=-self._speed_constraint_scale * stored(model.multiplier_sensor)[:n_rows, 1],
            hitches=hitches,
            steer_angle=np.zeros(n_rows) if steer is None else np.asarray(steer.angle(t), dtype=float),
        )

    def _last_run(self, states: np.ndarray) -> ExudynRecording:
        recording = self.last_recording
        if recording is None or states is not self._last_states:
            raise ValueError("the Exudyn engine computes outputs only for the states of its last run")
        return recording

    def _outputs(self, speed: float, states: np.ndarray):
        """Slip angles and tyre forces from Exudyn's recorded kinematics and the run's steer angle
        (the steered wheels' slip is alpha - delta); the recorded drive force."""
        recording = self._last_run(states)
        u_x, u_y = self.wheel_velocities(recording.coordinates, recording.velocities)
        delta = recording.steer_angle
        tan_slip = np.column_stack(
            [_tan_slip(u_x[:, j], u_y[:, j], w, delta, np.tan) for j, w in enumerate(self._wheels)]
        ).reshape(u_x.shape)
        forces = np.zeros_like(tan_slip)
        for j, wheel in enumerate(self._wheels):
            forces[:, j] = tyre_model(wheel.model).lateral_force(
                tan_slip[:, j], wheel.load_N, wheel.cornering_stiffness_N_per_rad, wheel.mu
            )
        return np.arctan(tan_slip), forces, recording.drive_force

    def _motion(self, speed: float, times: np.ndarray, states: np.ndarray, steer) -> Motion:
        """The :class:`Motion` of the last run from Exudyn's nodes: their recorded poses and
        accelerations (a_y = -sin(psi) X'' + cos(psi) Y'' + a psi'' at a point a [m] ahead of the
        mass centre on the unit's x axis)."""
        recording = self._last_run(states)
        if len(times) != len(recording.t):
            raise ValueError("the Exudyn engine computes the motion only for the times of its last run")
        psi, acceleration = recording.coordinates[:, :, 2], recording.accelerations
        cm = -np.sin(psi) * acceleration[:, :, 0] + np.cos(psi) * acceleration[:, :, 1]
        axles = [
            cm[:, i] + (axle.x_m - unit.cm_x_m) * acceleration[:, i, 2]
            for i, unit in enumerate(self.vehicle.units)
            for axle in unit.axles
        ]
        return Motion(
            poses=recording.coordinates.copy(),
            cm_lateral_acceleration=cm,
            axle_lateral_acceleration=np.column_stack(axles).reshape(len(times), len(axles)),
            steer_angle=np.zeros(len(times)) if steer is None else np.asarray(steer.angle(times), float),
        )
