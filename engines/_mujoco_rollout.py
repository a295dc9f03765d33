"""Runs of a model with the ``combistab.tyres`` plugin by ``mujoco.rollout``, one or many at once.

The plugin does everything inside ``mj_step`` (tyre and drive forces, the speed projection), so
a run is MuJoCo stepping alone: :func:`rollout_runs` sets each case's initial state (qpos, qvel
and the plugin's speed), lets ``mujoco.rollout`` take the steps, on ``threads`` threads when there
are several cases, and reads what a run needs from the returned states: the samples, where a run
left the model's range, the speed diagnostics. The contract items of the engines hold as for the
callback engine (``_mujoco.py``):

- Divergence. A step is the first bad one if the plugin recorded trouble (a wheel rolling back,
  a non-finite force: the time of the RK4 stage that found it), the state is not finite, an
  articulation angle reached ``JACKKNIFE_RAD`` (the time at the end of that step), or its time did
  not advance (``mujoco.rollout`` stops at MuJoCo's first warning, a value past 1e10, and repeats
  the last state: those samples are no motion); the run keeps the samples before that step, as
  the callback engine does.
- Budget. The steps go in chunks of at most :data:`CHUNK_STEPS` (whole sample intervals); after
  each chunk the wall clock is checked, so a run stops within one chunk of its budget
  (about 10 ms on 8 units) with the samples it finished.

The step is constant, ``sample_step / ceil(sample_step / step_s)``: the samples fall on steps.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco import rollout as mujoco_rollout

from ._engine import JACKKNIFE, JACKKNIFE_RAD, NON_FINITE, ROLLING_BACK, Status
from ._mujoco_plugin import STATE_FIELDS, TROUBLE_ROLLING_BACK

MUJOCO_STOPPED = (
    "MuJoCo stopped stepping (its warning for a position, velocity or acceleration that is not "
    "finite or past 1e10)"
)
"""The divergence reason when ``mujoco.rollout`` stopped at a warning of MuJoCo's."""

CHUNK_STEPS = 2000
"""Most steps per ``mujoco.rollout`` call: the resolution of the budget check."""

_FULL_PHYSICS = mujoco.mjtState.mjSTATE_FULLPHYSICS.value


@dataclass(frozen=True)
class StateLayout:
    """Where a model's parts lie in its ``mjSTATE_FULLPHYSICS`` vector (slices)."""

    size: int
    time: int
    qpos: slice
    qvel: slice
    plugin: slice

    @classmethod
    def of(cls, model: mujoco.MjModel) -> StateLayout:
        offsets, offset = {}, 0
        bits = sorted(
            (member.value, name)
            for name, member in mujoco.mjtState.__members__.items()
            if name.startswith("mjSTATE_") and member.value and not member.value & (member.value - 1)
        )
        # The single bits of the full-physics specification, in MuJoCo's order (by value).
        for value, name in bits:
            if value & _FULL_PHYSICS:
                size = mujoco.mj_stateSize(model, value)
                offsets[name] = slice(offset, offset + size)
                offset += size
        if offset != mujoco.mj_stateSize(model, _FULL_PHYSICS):
            raise RuntimeError("the full-physics state layout does not add up (a bug of this engine)")
        return cls(
            size=offset,
            time=offsets["mjSTATE_TIME"].start,
            qpos=offsets["mjSTATE_QPOS"],
            qvel=offsets["mjSTATE_QVEL"],
            plugin=offsets["mjSTATE_PLUGIN"],
        )


@dataclass(frozen=True)
class RolloutRun:
    """One case's result: ``qpos`` (n_t, nq), ``qvel`` (n_t, nv) at the sample times ``t`` (n_t,)
    [s] it reached, its status, message and cost (``steps``, ``evaluations``: 4 per RK4 step,
    ``max_speed_error_mps`` and ``max_step_drift_mps`` as in the callback engine)."""

    t: np.ndarray
    qpos: np.ndarray
    qvel: np.ndarray
    status: Status
    message: str
    cost: dict


def initial_full_state(
    model: mujoco.MjModel, data: mujoco.MjData, qpos, qvel, speed_mps: float
) -> np.ndarray:
    """The full-physics state (StateLayout.size,) of a run: reset, then qpos, qvel and the plugin's
    speed set (its other entries as ``reset`` left them)."""
    mujoco.mj_resetData(model, data)
    data.qpos[:], data.qvel[:] = qpos, qvel
    data.plugin_state[STATE_FIELDS.index("speed")] = speed_mps
    state = np.empty(mujoco.mj_stateSize(model, _FULL_PHYSICS))
    mujoco.mj_getState(model, data, state, _FULL_PHYSICS)
    return state


def _first_bad_step(states: np.ndarray, layout: StateLayout, n_angles: int, start_time: float):
    """(index, message) of the first step of ``states`` (n_steps, size) out of range, or None.

    ``start_time`` [s]: the time of the state the chunk started from. A step whose time did not
    advance is one ``mujoco.rollout`` did not take: it stops at MuJoCo's first warning (a
    position, velocity or acceleration not finite or past 1e10) and repeats the last state.
    """
    plugin = states[:, layout.plugin]
    trouble = plugin[:, STATE_FIELDS.index("trouble")] != 0
    qpos, qvel = states[:, layout.qpos], states[:, layout.qvel]
    finite = np.isfinite(qpos).all(axis=1) & np.isfinite(qvel).all(axis=1)
    angles = np.abs(qpos[:, 3 : 3 + n_angles])
    jackknife = (angles >= JACKKNIFE_RAD).any(axis=1) if n_angles else np.zeros(len(states), bool)
    times = states[:, layout.time]
    stalled = ~(np.diff(np.concatenate([[start_time], times])) > 0)
    bad = np.flatnonzero(trouble | ~finite | jackknife | stalled)
    if not len(bad):
        return None
    i = int(bad[0])
    if stalled[i] and not trouble[i]:
        return i, f"diverged at t = {times[i]:.4f} s: {MUJOCO_STOPPED}"
    if trouble[i]:
        code = plugin[i, STATE_FIELDS.index("trouble")]
        when = plugin[i, STATE_FIELDS.index("trouble_time")]
        return (
            i,
            f"diverged at t = {when:.4f} s: {ROLLING_BACK if code == TROUBLE_ROLLING_BACK else NON_FINITE}",
        )
    reason = NON_FINITE if not finite[i] else JACKKNIFE
    return i, f"diverged at t = {states[i, layout.time]:.4f} s: {reason}"


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity where the system says, else all)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def rollout_runs(
    model: mujoco.MjModel,
    initial_states: np.ndarray,
    sample_times: np.ndarray,
    step_s: float,
    budget_s: float,
    *,
    n_angles: int,
    threads: int | None = None,
) -> list[RolloutRun]:
    """Roll every case of ``initial_states`` (n_cases, size) through ``sample_times`` (n_t,) [s].

    ``model.opt.timestep`` is set to the run's step; the cases run on ``threads`` threads (default
    :func:`usable_cores`; each a ``MjData`` of its own; results bit-identical to one thread). A
    case that starts with an articulation angle at or past ``JACKKNIFE_RAD`` is diverged at
    once. ``budget_s`` is the wall-clock budget of the whole call.
    """
    deadline = time.perf_counter() + budget_s
    layout = StateLayout.of(model)
    n_cases, n_t = len(initial_states), len(sample_times)
    sample_step = (sample_times[-1] - sample_times[0]) / (n_t - 1) if n_t > 1 else step_s
    if n_t > 1 and np.max(np.abs(np.diff(sample_times) - sample_step)) > 1e-9 * max(1.0, sample_times[-1]):
        raise ValueError("the plugin engine needs equally spaced sample times")
    per_sample = max(1, math.ceil(sample_step / step_s - 1e-9))
    model.opt.timestep = sample_step / per_sample
    # Per case, qpos and qvel side by side at each sample time (not the whole state: an hour
    # simulated on 8 units would take 220 MB).
    positions = np.r_[layout.qpos, layout.qvel]
    samples = [np.zeros((n_t, len(positions))) for _ in range(n_cases)]
    for case in range(n_cases):
        samples[case][0] = initial_states[case][positions]
    reached = [1] * n_cases  # samples recorded
    ends: list[tuple[Status, str] | None] = [None] * n_cases
    for case, state in enumerate(initial_states):
        if n_angles and np.max(np.abs(state[layout.qpos][3 : 3 + n_angles])) >= JACKKNIFE_RAD:
            ends[case] = (Status.DIVERGED, f"diverged at t = {state[layout.time]:.4f} s: {JACKKNIFE}")
    drift = [0.0] * n_cases
    residual = [0.0] * n_cases
    steps_taken = [0] * n_cases
    current = np.array(initial_states, dtype=float)
    chunk_samples = max(1, CHUNK_STEPS // per_sample)
    n_threads = max(1, min(usable_cores() if threads is None else threads, n_cases))
    datas = [mujoco.MjData(model) for _ in range(n_threads)]
    pool = mujoco_rollout.Rollout(nthread=n_threads if n_threads > 1 else 0)
    try:
        done = 1
        while done < n_t:
            active = [c for c in range(n_cases) if ends[c] is None]
            if not active:
                break
            if time.perf_counter() > deadline:
                for c in active:
                    ends[c] = (Status.TIMEOUT, "")
                break
            n_samples = min(chunk_samples, n_t - done)
            n_steps = n_samples * per_sample
            states, _ = pool.rollout(model, datas, current[active], nstep=n_steps)
            for row, case in enumerate(active):
                trajectory = states[row]
                bad = _first_bad_step(trajectory, layout, n_angles, float(current[case, layout.time]))
                good = trajectory if bad is None else trajectory[: bad[0]]
                plugin = good[:, layout.plugin]
                if len(good):
                    drift[case] = max(
                        drift[case], float(np.max(np.abs(plugin[:, STATE_FIELDS.index("drift")])))
                    )
                    residual[case] = max(
                        residual[case], float(np.max(np.abs(plugin[:, STATE_FIELDS.index("residual")])))
                    )
                complete = len(good) // per_sample if bad is not None else n_samples
                sampled = trajectory[per_sample - 1 :: per_sample][:complete]
                samples[case][done : done + complete] = sampled[:, positions]
                reached[case] = done + complete
                steps_taken[case] += n_steps if bad is None else bad[0] + 1
                if bad is not None:
                    ends[case] = (Status.DIVERGED, bad[1])
                else:
                    current[case] = trajectory[-1]
            done += n_samples
    finally:
        pool.close()
    runs = []
    nq = layout.qpos.stop - layout.qpos.start
    for case in range(n_cases):
        status, message = ends[case] or (Status.COMPLETED, "")
        kept = samples[case][: reached[case]]
        cost = {
            "steps": steps_taken[case],
            "evaluations": 4 * steps_taken[case],
            "max_speed_error_mps": residual[case],
            "max_step_drift_mps": drift[case],
        }
        runs.append(
            RolloutRun(
                t=np.array(sample_times[: reached[case]], dtype=float),
                qpos=kept[:, :nq],
                qvel=kept[:, nq:],
                status=status,
                message=message,
                cost=cost,
            )
        )
    return runs
