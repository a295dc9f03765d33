"""Benchmark of the engines, side by side in one process: 60 s simulated on the default vehicle.

For every engine at its default step or tolerance, from a 0.01 rad articulation angle at
24 m/s (just below V_c), it prints the median wall time over ``--repeat`` runs of

- the integration alone (``outputs=False``), against the goal (native < 0.05 s, exudyn and
  mujoco < 0.5 s), and the real-time factor (simulated / wall seconds);
- the whole run with the per-sample outputs (slip angles, tyre forces, drive force);

then the ratios between engines, the native engine's right-hand side three ways (the generated
C compiled to machine code, the generated NumPy module, and a plain ``sympy.lambdify`` of Kane's
equations solved by ``numpy.linalg.solve``) per call and per run, and ``onset`` for one engine
(goal < 20 s).

Run: ``python -m combistab.engines.benchmark [--repeat 5] [--engines native,exudyn,mujoco]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import timeit

import numpy as np

GOALS_S = {"native": 0.05, "exudyn": 0.5, "mujoco": 0.5}
"""The issue's wall-time goals for 60 s simulated [s]."""

SIMULATED_S = 60.0
SPEED_MPS = 24.0
START = (0.01, 0.0, 0.0, 0.0)


def _median_seconds(function, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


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


def main(argv: list[str] | None = None) -> int:
    from combistab.derive import predict
    from combistab.engines import make_engine, onset_speed
    from combistab.scenarios import bundled_vehicle, load_vehicle

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=5, help="runs per figure (the median is printed)")
    parser.add_argument("--engines", default="native,exudyn,mujoco", help="comma-separated engine names")
    parser.add_argument("--onset-engine", default="mujoco", help="engine whose onset search is timed")
    args = parser.parse_args(argv)
    vehicle = load_vehicle(bundled_vehicle())
    names = args.engines.split(",")

    print(
        f"{SIMULATED_S:g} s simulated, {vehicle.name}, {SPEED_MPS:g} m/s, phi_1(0) = {START[0]} rad, "
        f"default steps; medians of {args.repeat} runs"
    )
    header = f"{'integrate [s]':>14s} {'goal [s]':>9s} {'real-time x':>12s} {'with outputs [s]':>17s}"
    print(f"  {'engine':8s} {header}")
    integrate = {}
    for name in names:
        build_start = time.perf_counter()
        engine = make_engine(name, vehicle)
        build = time.perf_counter() - build_start
        engine.run(SPEED_MPS, START, 1.0)  # warm-up: compilation, caches
        integrate[name] = _median_seconds(
            lambda e=engine: e.run(SPEED_MPS, START, SIMULATED_S, outputs=False), args.repeat
        )
        whole = _median_seconds(
            lambda e=engine: e.run(SPEED_MPS, START, SIMULATED_S), max(1, args.repeat // 2)
        )
        goal = GOALS_S.get(name)
        verdict = "" if goal is None else ("  meets goal" if integrate[name] < goal else "  MISSES goal")
        print(
            f"  {name:8s} {integrate[name]:14.4f} {goal if goal else float('nan'):9.2f} "
            f"{SIMULATED_S / integrate[name]:12.0f} {whole:17.4f}{verdict}   (build {build:.2f} s)"
        )
    print("ratios of integration wall times (row / column):")
    print("  " + " " * 8 + "".join(f"{n:>10s}" for n in names))
    for a in names:
        print(f"  {a:8s}" + "".join(f"{integrate[a] / integrate[b]:10.2f}" for b in names))

    _rhs_comparison(vehicle, args.repeat)

    predicted = predict(vehicle, order=3).critical.speed_mps
    engine = make_engine(args.onset_engine, vehicle)
    start = time.perf_counter()
    onset = onset_speed(engine, predicted)
    seconds = time.perf_counter() - start
    print(
        f"\nonset, {args.onset_engine}: {onset.onset_speed_mps:.6f} m/s vs predicted {predicted:.6f} "
        f"({(onset.onset_speed_mps - predicted) / predicted:+.1e}), "
        f"{len(onset.samples)} runs in {seconds:.1f} s (goal < 20 s)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
