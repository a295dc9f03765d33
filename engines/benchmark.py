"""Benchmark of the engines, side by side in one process: 60 s simulated on one vehicle.

For every engine at its default step or tolerance, from a 0.01 rad articulation angle phi_1 at
``--speed`` (default 24 m/s: just below V_c = 24.21 m/s on the default vehicle, 2 % above the
8-unit chain's 23.50 m/s, below the 6-unit chain's 27.38 m/s), it prints the median wall time
over ``--repeat`` runs of

- the integration alone (``outputs=False``), against the goal, its ratio to native's median, and
  the real-time factor (simulated / wall seconds); beside it the process's CPU time (median) and
  its ratio to native's, which a busy machine disturbs far less than the wall time;
- the whole run with the per-sample outputs (slip angles, tyre forces, drive force);

then the ratios between engines and ``onset`` for each of ``--onset-engines``. Goals: on the
default vehicle native < 0.05 s, exudyn and mujoco < 0.5 s, onset < 20 s; on any other vehicle
(``--vehicle FILE`` or ``--units N``, an N-unit chain of the A-double's units from
``scenarios/_vehicle_chain.py``) issue 12's: native < 0.2 s, exudyn and mujoco within 10x
native's measured median, onset < 60 s. On the default vehicle only (Kane's equations of a long
chain take minutes to lambdify), the native right-hand side three ways (the generated C compiled
to machine code, the generated NumPy module, and a plain ``sympy.lambdify`` of Kane's equations
solved by ``numpy.linalg.solve``) per call and per run.

Engines are built (and native's equations derived, through the derivation cache) before timing;
the build time is printed beside each row, and a row whose run does not complete says so.

Run: ``python -m combistab.engines.benchmark [--repeat 5] [--engines native,exudyn,mujoco]
[--vehicle FILE | --units N] [--speed 24] [--onset-engines mujoco]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import timeit

import numpy as np

GOALS_S = {"native": 0.05, "exudyn": 0.5, "mujoco": 0.5}
"""The wall-time goals for 60 s simulated on the default vehicle [s]."""

LONG_CHAIN_NATIVE_GOAL_S = 0.2
"""Issue 12's goal for native on a long chain (8 units), 60 s simulated [s]."""

LONG_CHAIN_RATIO_GOAL = 10.0
"""Issue 12's goal for exudyn and mujoco on a long chain: within this factor of native's time."""

ONSET_GOAL_S = {"default": 20.0, "other": 60.0}
"""``onset`` wall-time goals [s]: on the default vehicle, and on any other (issue 12, 8 units)."""

SIMULATED_S = 60.0
SPEED_MPS = 24.0
START = (0.01, 0.0, 0.0, 0.0)
"""The start on the default vehicle (two units); on others phi_1 = 0.01 rad, the rest zero."""


def start_state(n_units: int) -> tuple[float, ...]:
    """phi_1 = 0.01 rad, every other state zero, for a chain of ``n_units`` units (2 n_units states)."""
    return (0.01,) + (0.0,) * (2 * n_units - 1)


def _median_seconds(function, repeat: int) -> float:
    return _median_times(function, repeat)[0]


def _median_times(function, repeat: int) -> tuple[float, float]:
    """(wall, CPU) seconds of ``function()``, each the median over ``repeat`` calls.

    The CPU time (this process's) is printed beside the wall time: on a shared machine the wall
    time also counts the waits for a core, the CPU time nearly not.
    """
    walls, cpus = [], []
    for _ in range(repeat):
        start, start_cpu = time.perf_counter(), time.process_time()
        function()
        walls.append(time.perf_counter() - start)
        cpus.append(time.process_time() - start_cpu)
    return statistics.median(walls), statistics.median(cpus)


def lambdified_rhs(vehicle):
    """f(y, V, p) from a plain ``sympy.lambdify`` of M(q) and F(q, u) + G(q) S(y): the baseline."""
    import sympy
    from combistab.derive import form_kane_equations, vehicle_model

    equations = form_kane_equations(vehicle_model(vehicle))
    forcing = equations.forcing + equations.tyre_gains * sympy.Matrix(equations.tyre_forces())
    arguments = [list(equations.states), equations.speed, list(equations.parameters)]
    mass = sympy.lambdify(arguments, equations.mass_matrix, "numpy")
    force = sympy.lambdify(arguments, forcing, "numpy")
    n_q = len(equations.coordinates)

    def rhs(y, V, p):
        u_dot = np.linalg.solve(mass(y, V, p), force(y, V, p)).ravel()
        return np.concatenate([np.asarray(y[n_q + 2 :]), u_dot])

    return rhs, [str(s) for s in equations.parameters]


def _rhs_comparison(vehicle, repeat: int) -> None:
    from combistab.derive import CompiledRHS, derive, vehicle_parameter_vector
    from combistab.engines import make_engine

    derivation = derive(vehicle, order=3)
    p = vehicle_parameter_vector(derivation, vehicle)
    y = np.array(START)
    lambdified, names = lambdified_rhs(vehicle)
    if names != list(derivation.parameters):
        raise AssertionError("lambdify's parameter order differs from the generated code's")
    compiled = CompiledRHS(derivation).bound(SPEED_MPS, p)
    reference = derivation.full.rhs(y, SPEED_MPS, p)
    kinds = {
        "compiled C (ctypes)": lambda: compiled(y),
        "generated NumPy": lambda: derivation.full.rhs(y, SPEED_MPS, p),
        "plain sympy.lambdify": lambda: lambdified(y, SPEED_MPS, p),
    }
    print("\nnative right-hand side, per call (median of 5 x 2000 calls):")
    for label, call in kinds.items():
        error = np.max(np.abs(call() - reference))
        per_call = statistics.median(timeit.repeat(call, number=2000, repeat=5)) / 2000
        print(f"  {label:22s} {per_call * 1e6:8.2f} us   max |f - generated NumPy| = {error:.1e}")
    print(f"native engine, {SIMULATED_S:g} s simulated, integration only (median of {repeat}):")
    base = None
    for kind in ("compiled", "python"):
        engine = make_engine("native", vehicle, rhs=kind)
        seconds = _median_seconds(
            lambda e=engine: e.run(SPEED_MPS, START, SIMULATED_S, outputs=False), repeat
        )
        base = base or seconds
        print(f"  rhs={kind:9s} {seconds:.4f} s  ({seconds / base:.1f}x compiled)")
    # The lambdified baseline through the same integrator settings, outside the engine.
    from scipy.integrate import solve_ivp

    engine = make_engine("native", vehicle)

    def lambdified_run():
        solve_ivp(
            lambda t, s: lambdified(s, SPEED_MPS, p),
            (0.0, SIMULATED_S),
            np.array(START),
            method=engine.method,
            rtol=engine.rtol,
            atol=engine.atol,
            t_eval=np.arange(0.0, SIMULATED_S + 0.005, 0.01),
        )

    seconds = _median_seconds(lambdified_run, max(1, repeat // 2))
    print(
        f"  plain lambdify  {seconds:.4f} s  ({seconds / base:.1f}x compiled; solve_ivp directly, no events)"
    )


def _exudyn_cost_breakdown(vehicle, speed: float, start, repeat: int, native_s: float | None) -> None:
    """Where Exudyn's time goes on a long chain: Newton iterations and the cost of each.

    Prints the run as built, then the same model with its tyre user functions detached (the
    chain then rolls straight: one Newton iteration per step): the floor that the speed
    constraint's Python user functions, the post-step check and Exudyn's own step set, whatever
    the tyre forces cost.
    """
    from combistab.engines import make_engine

    engine = make_engine("exudyn", vehicle)
    print("exudyn, where the time goes (60 s simulated):")
    for case in ("as built", "tyre forces detached"):
        if case != "as built":
            # The engine's private model: a diagnostic of this benchmark only, never a result.
            for _, item, _ in engine._model.tyre_functions:
                engine._model.mbs.SetObjectParameter(item, "forceUserFunction", 0)
        run = engine.run(speed, start, SIMULATED_S, outputs=False)
        seconds = _median_seconds(lambda: engine.run(speed, start, SIMULATED_S, outputs=False), repeat)
        iterations, steps = run.cost["newton_iterations"], run.cost["steps"]
        ratio = seconds / native_s if native_s else float("nan")
        print(
            f"  {case:21s} {seconds:7.3f} s = {ratio:6.1f} x native; {steps} steps, "
            f"{iterations / steps:.2f} Newton iterations per step, "
            f"{1e6 * seconds / iterations:.1f} us per iteration ({run.status.value})"
        )


ROLLOUT_RUNS = 32
"""Runs of the rollout benchmark (issue 15: 32 runs on 2 threads >= 1.8x faster than serial)."""


def _mujoco_plugin_figures(vehicle, speed: float, start, repeat: int, native_s: float | None) -> None:
    """The plugin engine beside the callback engine, MuJoCo's own floor, and threaded rollouts.

    - ``mujoco`` (the ``combistab.tyres`` plugin) and ``forces="compiled"`` (the callback with
      the compiled tyre kernel, the engine before the plugin), 60 s integration medians;
    - the floor: the same model without tyres and drive (no plugin), 60 s of RK4 steps by
      ``mujoco.rollout``: what MuJoCo itself costs at this step;
    - :data:`ROLLOUT_RUNS` runs (speeds spread over +-10 %) as one rollout batch: on one thread
      and on every core of this process, interleaved, medians of at least 7, the speed-up and
      whether the states are identical.
    """
    import mujoco
    from combistab.engines import make_engine
    from combistab.engines._mujoco import vehicle_mjcf
    from combistab.engines._mujoco_rollout import initial_full_state, rollout_runs, usable_cores

    print("mujoco, plugin against callback (60 s simulated):")
    times = {}
    for forces in ("plugin", "compiled"):
        engine = make_engine("mujoco", vehicle, forces=forces)
        engine.run(speed, start, 1.0)
        times[forces] = _median_seconds(
            lambda e=engine: e.run(speed, start, SIMULATED_S, outputs=False), repeat
        )
        ratio = times[forces] / native_s if native_s else float("nan")
        print(f"  {forces:8s} {times[forces]:8.4f} s = {ratio:6.1f} x native")
    print(f"  plugin is {times['compiled'] / times['plugin']:.2f}x faster than the callback")
    bare = mujoco.MjModel.from_xml_string(vehicle_mjcf(vehicle))
    data = mujoco.MjData(bare)
    data.qvel[0] = speed
    state = np.empty(mujoco.mj_stateSize(bare, mujoco.mjtState.mjSTATE_FULLPHYSICS.value))
    mujoco.mj_getState(bare, data, state, mujoco.mjtState.mjSTATE_FULLPHYSICS.value)
    sample_times = 0.01 * np.arange(int(SIMULATED_S / 0.01) + 1)

    def floor():
        from mujoco import rollout

        rollout.rollout(bare, data, state[None], nstep=len(sample_times) - 1)

    floor_s = _median_seconds(floor, repeat)
    ratio = floor_s / native_s if native_s else float("nan")
    print(
        f"  MuJoCo alone (no tyres, no drive: {len(sample_times) - 1} RK4 steps): {floor_s:.4f} s = "
        f"{ratio:.1f} x native; the plugin adds {times['plugin'] / floor_s - 1:+.0%}"
    )
    engine = make_engine("mujoco", vehicle)
    speeds = list(np.linspace(0.9 * speed, 1.1 * speed, ROLLOUT_RUNS))
    starts = [np.asarray(start, dtype=float)] * ROLLOUT_RUNS
    cases = np.array(
        [
            initial_full_state(engine.model, mujoco.MjData(engine.model), *engine.initial_qpos_qvel(v, x), v)
            for v, x in zip(speeds, starts, strict=True)
        ]
    )
    threads = usable_cores()
    results, times = {}, {1: [], threads: []}
    # Interleaved (1 thread, all, 1 thread, ...), so that a drift of the machine's speed (shared
    # hosts vary by 30 % within a minute here) hits both alike.
    for _ in range(max(repeat, 7)):
        for n in times:
            start_time = time.perf_counter()
            results[n] = rollout_runs(
                engine.model,
                cases,
                sample_times,
                engine.step_s,
                1e9,
                n_angles=len(vehicle.units) - 1,
                threads=n,
            )
            times[n].append(time.perf_counter() - start_time)
    medians = {n: statistics.median(t) for n, t in times.items()}
    identical = all(
        np.array_equal(a.qpos, b.qpos) and np.array_equal(a.qvel, b.qvel)
        for a, b in zip(results[1], results[threads], strict=True)
    )
    print(
        f"  rollout of {ROLLOUT_RUNS} runs: 1 thread {medians[1]:.3f} s, {threads} threads "
        f"{medians[threads]:.3f} s: {medians[1] / medians[threads]:.2f}x faster; states "
        f"{'bit-identical' if identical else 'DIFFERENT'} (goal on 2 threads: >= 1.8x, identical)"
    )


def _goal_s(name: str, default_vehicle: bool, native_s: float | None) -> float | None:
    """The wall-time goal [s] of one engine's 60 s integration (module docstring), if any."""
    if default_vehicle:
        return GOALS_S.get(name)
    if name == "native":
        return LONG_CHAIN_NATIVE_GOAL_S
    if name in ("exudyn", "mujoco") and native_s is not None:
        return LONG_CHAIN_RATIO_GOAL * native_s
    return None


def main(argv: list[str] | None = None) -> int:
    from combistab.derive import predict
    from combistab.engines import make_engine, onset_speed, suitable_method
    from combistab.scenarios import bundled_vehicle, chain_vehicle, load_vehicle

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=5, help="runs per figure (the median is printed)")
    parser.add_argument("--engines", default="native,exudyn,mujoco", help="comma-separated engine names")
    parser.add_argument(
        "--onset-engines",
        "--onset-engine",
        default="mujoco",
        help="comma-separated engines whose onset is timed",
    )
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--vehicle", help="vehicle file (default: the bundled default vehicle)")
    which.add_argument("--units", type=int, help="an N-unit chain of the A-double's units instead")
    parser.add_argument("--speed", type=float, default=SPEED_MPS, help="forward speed [m/s]")
    args = parser.parse_args(argv)
    default_vehicle = args.vehicle is None and args.units is None
    if args.units is not None:
        vehicle = chain_vehicle(args.units)
    else:
        vehicle = load_vehicle(args.vehicle or bundled_vehicle())
    names = args.engines.split(",")
    start = START if default_vehicle else start_state(len(vehicle.units))
    speed = args.speed

    print(
        f"{SIMULATED_S:g} s simulated, {vehicle.name} ({len(vehicle.units)} units), {speed:g} m/s, "
        f"phi_1(0) = {start[0]} rad, default steps; medians of {args.repeat} runs"
    )
    header = (
        f"{'integrate [s]':>14s} {'goal [s]':>9s} {'x native':>9s} {'real-time x':>12s} "
        f"{'with outputs [s]':>17s} {'CPU [s]':>8s} {'CPU x native':>13s}"
    )
    print(f"  {'engine':8s} {header}")
    integrate, cpu = {}, {}
    # native first, when it is timed: the others' goals are relative to it.
    for name in sorted(names, key=lambda n: n != "native"):
        build_start = time.perf_counter()
        engine = make_engine(name, vehicle)
        engine.run(speed, start, 1.0)  # warm-up: compilation, caches
        build = time.perf_counter() - build_start
        check = engine.run(speed, start, SIMULATED_S, outputs=False)
        if check.status.value != "completed":
            print(f"  {name:8s} the run did not complete ({check.message}): its times are not comparable")
        integrate[name], cpu[name] = _median_times(
            lambda e=engine: e.run(speed, start, SIMULATED_S, outputs=False), args.repeat
        )
        whole = _median_seconds(lambda e=engine: e.run(speed, start, SIMULATED_S), max(1, args.repeat // 2))
        goal = _goal_s(name, default_vehicle, integrate.get("native"))
        verdict = "" if goal is None else ("  meets goal" if integrate[name] < goal else "  MISSES goal")
        ratio = integrate[name] / integrate["native"] if "native" in integrate else float("nan")
        cpu_ratio = cpu[name] / cpu["native"] if "native" in cpu else float("nan")
        print(
            f"  {name:8s} {integrate[name]:14.4f} {goal if goal else float('nan'):9.2f} {ratio:9.2f} "
            f"{SIMULATED_S / integrate[name]:12.0f} {whole:17.4f} {cpu[name]:8.4f} {cpu_ratio:13.2f}"
            f"{verdict}   (build + 1 s warm-up run {build:.2f} s)"
        )
    print("ratios of integration wall times (row / column):")
    print("  " + " " * 8 + "".join(f"{n:>10s}" for n in names))
    for a in names:
        print(f"  {a:8s}" + "".join(f"{integrate[a] / integrate[b]:10.2f}" for b in names))

    if default_vehicle:
        _rhs_comparison(vehicle, args.repeat)
    elif "exudyn" in names:
        _exudyn_cost_breakdown(vehicle, speed, start, args.repeat, integrate.get("native"))
    if "mujoco" in names:
        _mujoco_plugin_figures(vehicle, speed, start, args.repeat, integrate.get("native"))

    critical = predict(vehicle, order=3).critical
    predicted = critical.speed_mps
    onset_goal = ONSET_GOAL_S["default" if default_vehicle else "other"]
    print()
    if predicted is None:
        print("onset: no predicted critical speed to start from; not timed")
        return 0
    for name in args.onset_engines.split(","):
        engine = make_engine(name, vehicle)
        start_time, start_cpu = time.perf_counter(), time.process_time()
        # The fit `combistab onset` uses for this mode and chain.
        method = suitable_method(critical.instability, len(vehicle.units))
        onset = onset_speed(engine, predicted, method=method)
        seconds, cpu_seconds = time.perf_counter() - start_time, time.process_time() - start_cpu
        print(
            f"onset, {name}: {onset.onset_speed_mps:.6f} m/s vs predicted {predicted:.6f} "
            f"({(onset.onset_speed_mps - predicted) / predicted:+.1e}), {len(onset.samples)} runs in "
            f"{seconds:.1f} s, CPU {cpu_seconds:.1f} s (goal < {onset_goal:g} s; engine built before)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
