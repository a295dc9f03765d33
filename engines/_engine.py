"""The engine interface: build once from a vehicle, then simulate runs at constant forward speed.

Contract for implementers (a subclass of :class:`Engine`):

1. ``__init__(vehicle, **options)`` builds everything that does not depend on the run (a
   model, generated code, compiled objects); it keeps no global state.
2. ``_run_impl(speed, initial_state, duration, sample_times, budget)`` integrates and returns
   ``(times, states, status, message, cost)``: times of shape (n_t,) [s] (the sample times up
   to where the run stopped), states of shape (n_t, n_states) in the common state order
   y = (phi_1..phi_{N-1}, v, r, dphi_1..dphi_{N-1}), a :class:`Status`, a message and a dict of
   cost counters (e.g. ``{"rhs_evaluations": 1234}``).
3. It stops with ``Status.DIVERGED`` (never an exception) when the motion leaves the model's
   range: an articulation angle past ``jackknife_rad``, a wheel whose longitudinal velocity is
   no longer positive (slip angle past 90 degrees), or a non-finite state; and with
   ``Status.TIMEOUT`` when the wall-clock budget is spent.
4. ``_outputs(speed, states)`` returns the slip angles, tyre forces and drive force at the
   sampled states, computed by the engine itself (its own kinematics and constraint force with
   the shared tyre plug-in), so that no engine borrows another's equations. It is called right
   after ``_run_impl`` with that run's states, so an engine may use what it recorded during
   the run (exudyn reads its constraint multiplier that way).
5. An engine does not judge whether its result is inside the model's range: :meth:`Engine.run`
   derives the validity flags (:mod:`._validity`: articulation past 30 degrees, a tyre past
   saturation, a drive force the towing unit's wheels cannot transmit) once, for every engine,
   from the states of ``_run_impl`` and the outputs of ``_outputs`` (maxima over the run; slip
   and drive force are not checked, None, when the run has no outputs).

:meth:`Engine.run` checks the arguments, calls ``_run_impl`` and ``_outputs`` and returns a
frozen :class:`RunResult` with its :class:`~._validity.Validity`.

Lateral runs (engines with ``lateral = True``): ``run(..., steer=SteerInput, motion=True)``.

6. ``_run_lateral_impl(speed, initial_state, duration, sample_times, budget, steer)`` is
   ``_run_impl`` with the steered wheels' slip angle alpha - delta(t) (``steer`` a
   :class:`~combistab.scenarios.SteerInput`, or None for straight ahead), recording what
   ``_motion`` needs.
7. ``_motion(speed, times, states, steer)`` returns the run's :class:`Motion` (poses of the units
   and lateral accelerations), from the engine's own bodies, called right after
   ``_run_lateral_impl``.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import time
from dataclasses import dataclass, field

import numpy as np

from ._validity import ModelLimits, Validity, run_validity

MAX_SAMPLES = 10_000_000
"""Most samples one run may return: the states of an 8-unit chain then take 1.3 GB (float64)."""

JACKKNIFE_RAD = np.pi / 2
"""Articulation angle [rad] past which a run counts as a jackknife (diverged)."""


JACKKNIFE = "an articulation angle reached 90 degrees (jackknife)"
ROLLING_BACK = "a wheel's longitudinal velocity reached zero (slip angle past 90 degrees)"
NON_FINITE = "the state became non-finite"
"""The reasons a run diverges, as every engine words them after "diverged at t = ... s: "."""


class Status(enum.Enum):
    """How a run ended."""

    COMPLETED = "completed"
    DIVERGED = "diverged"
    TIMEOUT = "timeout"
    FAILED = "failed"


STATUS_MESSAGES = {
    Status.COMPLETED: "the run reached its duration",
    Status.DIVERGED: "the motion left the model's range",
    Status.TIMEOUT: "the wall-clock budget was spent; raise budget_s to run longer",
    Status.FAILED: "the integrator failed",
}


@dataclass(frozen=True)
class Motion:
    """Where the units went in a lateral run, sampled at the run's times (arrays read-only).

    poses : (n_t, n_units, 3): X [m], Y [m] of each unit's mass centre in the road frame and its
        heading psi [rad]; unit 0's mass centre starts at the origin heading along X, the others
        where the initial articulation angles put them.
    cm_lateral_acceleration : (n_t, n_units) [m/s^2]: each mass centre's acceleration along its
        own unit's y axis (to the left).
    axle_lateral_acceleration : (n_t, n_axles) [m/s^2]: the same at each axle's centre (x_m, 0),
        axles unit by unit in file order (:meth:`Engine.vehicle_axles`).
    steer_angle : (n_t,) [rad]: delta at the samples (zeros when driven straight ahead).
    """

    poses: np.ndarray
    cm_lateral_acceleration: np.ndarray
    axle_lateral_acceleration: np.ndarray
    steer_angle: np.ndarray

    def __post_init__(self):
        for a in (self.poses, self.cm_lateral_acceleration, self.axle_lateral_acceleration, self.steer_angle):
            a.setflags(write=False)


@dataclass(frozen=True)
class RunResult:
    """One simulated run (arrays are read-only).

    t : (n_t,) [s]; x : (n_t, n_states) in the common state order [rad, m/s, rad/s];
    slip_angle : (n_t, n_tyres) [rad]; tyre_force : (n_t, n_tyres) lateral forces [N];
    drive_force : (n_t,) [N]; status, message; cost : counters of the engine's work;
    wall_seconds : time the run took; validity : the flags of :mod:`._validity` (None for a
    result not made by :meth:`Engine.run`, e.g. one read back from a file); motion : the
    :class:`Motion` of a lateral run (``run(..., motion=True)``), else None.
    """

    engine: str
    speed_mps: float
    states: tuple[str, ...]
    t: np.ndarray
    x: np.ndarray
    slip_angle: np.ndarray
    tyre_force: np.ndarray
    drive_force: np.ndarray
    status: Status
    message: str
    cost: dict = field(default_factory=dict)
    wall_seconds: float = 0.0
    validity: Validity | None = None
    motion: Motion | None = None

    def summary(self) -> dict:
        """The run's JSON-ready summary (no arrays): engine, speed, status, message, cost, states,
        validity (its flags' document, or None)."""
        return {
            "engine": self.engine,
            "speed_mps": self.speed_mps,
            "status": self.status.value,
            "message": self.message,
            "wall_seconds": self.wall_seconds,
            "cost": self.cost,
            "states": list(self.states),
            "validity": None if self.validity is None else self.validity.document(),
        }

    def state(self, name: str) -> np.ndarray:
        """One state's time history, by name (e.g. 'phi_1')."""
        try:
            return self.x[:, self.states.index(name)]
        except ValueError:
            raise ValueError(f"Invalid state {name!r}. Valid names: {list(self.states)}") from None


def state_names(n_units: int) -> tuple[str, ...]:
    """The common state order for a chain of ``n_units`` units (as derive/ names them)."""
    articulations = range(1, n_units)
    return (*(f"phi_{i}" for i in articulations), "v", "r", *(f"dphi_{i}" for i in articulations))


def _check_state(initial_state, n: int) -> np.ndarray:
    state = np.asarray(initial_state, dtype=float)
    if state.shape != (n,):
        raise ValueError(f"initial_state must have shape ({n},), got {state.shape}")
    if not np.all(np.isfinite(state)):
        raise ValueError("initial_state must be finite")
    return state


class Engine:
    """Base class of the engines (see the module docstring for the contract)."""

    name = "engine"

    runs_in_parallel = False
    """True for an engine whose :meth:`_run_many_impl` runs independent cases at once."""

    lateral = False
    """True for an engine with :meth:`_run_lateral_impl` and :meth:`_motion` (steer input, motion)."""

    def __init__(self, vehicle):
        self.vehicle = vehicle
        self.state_names = state_names(len(vehicle.units))

    @property
    def limits(self) -> ModelLimits | None:
        """The vehicle's validity limits (:mod:`._validity`), computed once; None without a vehicle
        (a test engine of a bare ODE: its runs then carry no flags)."""
        if "_limits" not in self.__dict__:
            vehicle = getattr(self, "vehicle", None)
            self._limits = None if vehicle is None else ModelLimits.of(vehicle)
        return self._limits

    def run(
        self,
        speed: float,
        initial_state,
        duration: float,
        *,
        sample_step: float = 0.01,
        budget_s: float = 300.0,
        outputs: bool = True,
        steer=None,
        motion: bool = False,
    ) -> RunResult:
        """Simulate ``duration`` seconds at forward speed ``speed`` from ``initial_state``.

        ``sample_step`` [s] spaces the returned samples; ``budget_s`` is the wall-clock budget;
        ``outputs=False`` skips the tyre and drive-force outputs (their arrays are then empty,
        shape (0, n_tyres) and (0,)), for runs that only need the states. ``steer`` (a
        :class:`~combistab.scenarios.SteerInput`) turns the steered axles by delta(t); ``motion``
        adds the :class:`Motion` (implied by ``steer``). Both need an engine with ``lateral``.
        """
        state, samples = self._checked(speed, initial_state, duration, sample_step)
        lateral = steer is not None or motion
        if lateral and not self.lateral:
            raise ValueError(f"engine {self.name!r} has no steer input or motion output (lateral runs)")
        start = time.perf_counter()
        if lateral:
            raw = self._run_lateral_impl(float(speed), state, float(duration), samples, budget_s, steer)
        else:
            raw = self._run_impl(float(speed), state, float(duration), samples, budget_s)
        wall = time.perf_counter() - start
        result = self._result(float(speed), raw, wall, outputs)
        if not lateral:
            return result
        return dataclasses.replace(result, motion=self._motion(float(speed), result.t, result.x, steer))

    def run_many(
        self,
        speeds,
        initial_states,
        duration: float,
        *,
        sample_step: float = 0.01,
        budget_s: float = 300.0,
        outputs: bool = True,
    ) -> list[RunResult]:
        """Independent runs, case k at ``speeds[k]`` from ``initial_states[k]``, each as :meth:`run`.

        Engines with ``runs_in_parallel`` (``mujoco`` with its plugin: one ``mujoco.rollout``
        batch on all cores) run them in :meth:`_run_many_impl`, with ``budget_s`` for the whole
        batch and each result's ``wall_seconds`` the batch's wall time divided by the number of
        cases; the others run them one after another.
        """
        speeds = [float(v) for v in speeds]
        if len(speeds) != len(initial_states):
            raise ValueError(f"{len(speeds)} speeds for {len(initial_states)} initial states")
        if not self.runs_in_parallel:
            return [
                self.run(v, x, duration, sample_step=sample_step, budget_s=budget_s, outputs=outputs)
                for v, x in zip(speeds, initial_states, strict=True)
            ]
        checked = [
            self._checked(v, x, duration, sample_step) for v, x in zip(speeds, initial_states, strict=True)
        ]
        if not checked:
            return []
        states, samples = [c[0] for c in checked], checked[0][1]
        start = time.perf_counter()
        raws = self._run_many_impl(speeds, states, float(duration), samples, budget_s)
        wall = (time.perf_counter() - start) / len(speeds)
        return [self._result(v, raw, wall, outputs) for v, raw in zip(speeds, raws, strict=True)]

    def _checked(self, speed, initial_state, duration, sample_step) -> tuple[np.ndarray, np.ndarray]:
        """(the initial state (n_states,), the sample times (n_t,) [s]) after checking arguments."""
        if not 0 < speed < math.inf:
            raise ValueError(f"speed must be a finite number > 0 m/s, got {speed!r}")
        if not 0 < duration < math.inf:
            raise ValueError(f"duration must be a finite number > 0 s, got {duration!r}")
        if not 0 < sample_step <= duration:
            raise ValueError(f"sample_step must be in (0, duration], got {sample_step!r}")
        if duration / sample_step > MAX_SAMPLES:
            raise ValueError(
                f"duration / sample_step = {duration / sample_step:.3g} samples: at most {MAX_SAMPLES} "
                "(raise sample_step or shorten the run)"
            )
        state = _check_state(initial_state, len(self.state_names))
        # k * sample_step up to the duration (rounding may not carry a sample past it).
        samples = sample_step * np.arange(int(np.floor(duration / sample_step + 1e-9)) + 1)
        # the last sample may land a rounding past the duration (3152.9999999999 steps counted as
        # 3153): it is the duration itself, which integrators' time spans must hold
        samples = np.minimum(samples, duration)
        return state, samples

    def _result(self, speed: float, raw, wall: float, outputs: bool) -> RunResult:
        """The :class:`RunResult` of one ``_run_impl`` return value ``raw``."""
        times, states, status, message, cost = raw
        if outputs:
            slip, forces, drive = self._outputs(speed, states)
        else:
            n_tyres = len(self.vehicle_tyres())
            slip, forces, drive = np.zeros((0, n_tyres)), np.zeros((0, n_tyres)), np.zeros(0)
        arrays = [np.asarray(a, dtype=float) for a in (times, states, slip, forces, drive)]
        for a in arrays:
            a.setflags(write=False)
        return RunResult(
            engine=self.name,
            speed_mps=speed,
            states=self.state_names,
            t=arrays[0],
            x=arrays[1],
            slip_angle=arrays[2],
            tyre_force=arrays[3],
            drive_force=arrays[4],
            status=status,
            message=message or STATUS_MESSAGES[status],
            cost=dict(cost),
            wall_seconds=wall,
            validity=None
            if self.limits is None
            else run_validity(
                self.limits, arrays[1], arrays[2], arrays[4], n_articulations=len(self.vehicle.units) - 1
            ),
        )

    def _run_many_impl(self, speeds, initial_states, duration, sample_times, budget_s) -> list[tuple]:
        """``_run_impl`` return values of independent cases, for engines with ``runs_in_parallel``;
        their ``_outputs`` must then work on any of the cases' states."""
        raise NotImplementedError

    def _run_impl(self, speed, initial_state, duration, sample_times, budget_s):
        raise NotImplementedError

    def _run_lateral_impl(self, speed, initial_state, duration, sample_times, budget_s, steer):
        raise NotImplementedError

    def _motion(self, speed: float, times: np.ndarray, states: np.ndarray, steer) -> Motion:
        raise NotImplementedError

    def _outputs(self, speed: float, states: np.ndarray):
        """(slip angle (n_t, n_tyres) [rad], tyre force (n_t, n_tyres) [N], drive force (n_t,) [N])."""
        raise NotImplementedError

    def vehicle_tyres(self) -> list[str]:
        """Names of the lumped wheels, in output order: '<unit>.axle<k>.<L|R>'."""
        return [
            f"{unit.name}.axle{k}.{side}"
            for unit in self.vehicle.units
            for k in range(len(unit.axles))
            for side in ("L", "R")
        ]

    def vehicle_axles(self) -> list[str]:
        """Names of the axles, in the order of :attr:`Motion.axle_lateral_acceleration`: '<unit>.axle<k>'."""
        return [f"{unit.name}.axle{k}" for unit in self.vehicle.units for k in range(len(unit.axles))]
