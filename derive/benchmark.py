"""Benchmark: the truncated derivation against the naive paths, on the same equations.

For each case (vehicle, order) this prints wall time, peak memory and output size of

- ``combistab``: :func:`combistab.derive.derive_model`, cold (no cache): the time to the
  truncated equations (Kane's equations and the truncated series, the product the naive paths
  are compared with), and the total with generated code and text;
- ``sympy``: the naive path in SymPy: the same full Kane equations with the tyre law
  substituted, explicit u' = M^-1 F (``LUsolve``), every state scaled by eps, then repeated
  differentiation in eps at eps = 0 (the k-th derivative over k! is the degree-k part), expanded
  into the coefficients of the monomials (the form of eqn (2));
- ``symengine``: the same differentiation on SymEngine expressions, then ``expand``.

Each path runs in its own subprocess (so peak memory is its own) under a wall-clock cap
(default 600 s) and a resident-memory cap (default 16 GiB, polled); past either it is reported as
"did not finish", with the last stage it reached. A naive path's time is that of the
differentiation (the issue's definition); reaching eqn (2)'s form needs the expansion into
monomial coefficients as well, reported as "coefficients at". Output size is the operation count
(``count_ops``) of everything a user must
evaluate: for combistab the coefficients plus the p_i definitions; for the naive paths the
expanded monomial coefficients, and for SymPy also after ``sympy.cse`` (the same
simplification as the p_i: shared sub-expressions named once) where the output is small enough
for cse to finish.

Run: ``python -m combistab.derive.benchmark [--cases a_double:5 ...] [--cap-seconds 600]``.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import resource
import sys
import tempfile
import time
from pathlib import Path

CASES = ("tractor_semitrailer:3", "tractor_semitrailer:5", "a_double:3", "a_double:5")
PATHS = ("combistab", "sympy", "symengine")


def _peak_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _vehicle_model(stem: str):
    from combistab.derive import vehicle_model
    from combistab.scenarios import bundled_vehicle, load_vehicle

    return vehicle_model(load_vehicle(bundled_vehicle(stem)))


def _run_combistab(stem: str, order: int) -> dict:
    import sympy
    from combistab.derive import derive_model
    from combistab.derive._writer import sympy_definitions

    model = _vehicle_model(stem)
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as cache:
        derivation = derive_model(model, order=order, cache_dir=Path(cache), use_cache=False)
    seconds = time.perf_counter() - start
    peak = _peak_mib()
    # Size by the same measure as the naive paths (SymPy count_ops), outside the timing.
    from combistab.derive import form_kane_equations, truncate

    truncated = truncate(form_kane_equations(model), order)
    rows, definitions = sympy_definitions(truncated)
    size = sum(sympy.count_ops(term) for row in rows for term in row) + sum(
        sympy.count_ops(e) for _, e in definitions
    )
    stats = derivation.stats
    return {
        # Time to the truncated equations (Kane + truncation): what the naive paths produce.
        "seconds": stats.kane_seconds + stats.truncation_seconds,
        "seconds_with_code": seconds,
        "peak_mib": peak,
        "operations": size,
        "straight_line_operations": stats.total_operations,
    }


def _naive_inputs(stem: str):
    import sympy
    from combistab.derive import form_kane_equations

    equations = form_kane_equations(_vehicle_model(stem))
    forces = sympy.Matrix(equations.tyre_forces())
    forcing = equations.forcing + equations.tyre_gains * forces
    return equations, forcing


def _run_sympy(stem: str, order: int, report) -> None:
    import sympy

    start = time.perf_counter()
    equations, forcing = _naive_inputs(stem)
    eps = sympy.Symbol("eps")
    accelerations = equations.mass_matrix.LUsolve(forcing)
    scaled = {s: eps * s for s in equations.states}
    parts = []
    for expr in accelerations:
        current = expr.subs(scaled)
        for k in range(1, order + 1):
            current = current.diff(eps)
            if k % 2:
                parts.append(current.subs(eps, 0) / sympy.factorial(k))
    seconds = time.perf_counter() - start
    result = {
        "seconds": seconds,
        "peak_mib": _peak_mib(),
        "operations_unexpanded": sum(sympy.count_ops(p) for p in parts),
    }
    report({**result, "stage": "differentiated"})
    # Eqn (2) needs the coefficient of every monomial in the states: expand and collect.
    coefficients = []
    for part in parts:
        coefficients.extend(sympy.Poly(sympy.expand(part), *equations.states).coeffs())
    result["seconds_to_coefficients"] = time.perf_counter() - start
    result["peak_mib"] = _peak_mib()
    result["operations"] = sum(sympy.count_ops(c) for c in coefficients)
    report({**result, "stage": "expanded"})
    if result["operations"] <= 2_000_000:  # cse of larger outputs would not finish within the cap
        replacements, reduced = sympy.cse(coefficients)
        result["operations_after_cse"] = sum(sympy.count_ops(e) for _, e in replacements) + sum(
            sympy.count_ops(e) for e in reduced
        )
        report({**result, "stage": "cse"})


def _symengine_ops(expr) -> int:
    """count_ops of a SymEngine expression (additions, multiplications, powers, functions)."""
    import symengine

    return int(symengine.count_ops(expr))


def _run_symengine(stem: str, order: int, report) -> None:
    import symengine

    start = time.perf_counter()
    equations, forcing = _naive_inputs(stem)
    eps = symengine.Symbol("eps")
    mass = symengine.Matrix(equations.mass_matrix.tolist())
    accelerations = mass.LUsolve(symengine.Matrix(list(forcing)))
    scaled = {symengine.sympify(s): eps * symengine.sympify(s) for s in equations.states}
    parts = []
    for expr in accelerations:
        current = symengine.sympify(expr).subs(scaled)
        for k in range(1, order + 1):
            current = current.diff(eps)
            if k % 2:
                parts.append(current.subs({eps: 0}) / math.factorial(k))
    seconds = time.perf_counter() - start
    result = {
        "seconds": seconds,
        "peak_mib": _peak_mib(),
        "operations_unexpanded": sum(_symengine_ops(p) for p in parts),
    }
    report({**result, "stage": "differentiated"})
    expanded = [symengine.expand(p) for p in parts]
    result["seconds_to_coefficients"] = time.perf_counter() - start
    result["peak_mib"] = _peak_mib()
    result["operations"] = sum(_symengine_ops(p) for p in expanded)
    report({**result, "stage": "expanded"})


def _run_combistab_staged(stem: str, order: int, report) -> None:
    report({**_run_combistab(stem, order), "stage": "done"})


_RUNNERS = {"combistab": _run_combistab_staged, "sympy": _run_sympy, "symengine": _run_symengine}
_FINAL_STAGE = {"combistab": "done", "sympy": "cse", "symengine": "expanded"}


def _die_with_parent() -> None:
    """Linux: have the kernel kill this child when the benchmark process dies (no orphans)."""
    try:
        import ctypes
        import signal

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except OSError:
        pass


def _child(path: str, stem: str, order: int, queue) -> None:
    _die_with_parent()
    try:
        _RUNNERS[path](stem, order, queue.put)
    except MemoryError:
        queue.put({"stage": "error", "reason": "memory cap"})
    except Exception as error:  # noqa: BLE001 - reported, the benchmark goes on
        queue.put({"stage": "error", "reason": f"{type(error).__name__}: {error}"})


def _resident_gib(pid: int) -> float:
    """Resident set of a process [GiB] from /proc (0 if it is gone)."""
    try:
        with open(f"/proc/{pid}/status") as status:
            for line in status:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 2**20
    except OSError:
        pass
    return 0.0


def run_case(path: str, stem: str, order: int, *, cap_seconds: float, memory_gib: float) -> dict:
    """One path on one case in a subprocess, capped in wall time and resident memory.

    The child reports after each stage; the result is the last stage reached, with
    ``status`` "ok" if it reached the final one, else "did not finish" and the reason.
    """
    import queue as queue_module

    context = multiprocessing.get_context("spawn")
    queue = context.Queue()
    process = context.Process(target=_child, args=(path, stem, order, queue))
    deadline = time.perf_counter() + cap_seconds
    process.start()
    last: dict = {}
    reason = None
    while True:
        try:
            message = queue.get(timeout=max(0.1, min(1.0, deadline - time.perf_counter())))
        except queue_module.Empty:
            if not process.is_alive():
                reason = reason or f"exit code {process.exitcode}"
                break
            if time.perf_counter() > deadline:
                reason = f"over {cap_seconds:.0f} s"
                process.kill()
                break
            if _resident_gib(process.pid) > memory_gib:
                reason = f"over {memory_gib:.0f} GiB resident"
                process.kill()
                break
            continue
        if message["stage"] == "error":
            reason = message["reason"]
            break
        last = message
        if message["stage"] == _FINAL_STAGE[path]:
            break
    process.join()
    if reason is None:
        return {"status": "ok", **last}
    return {"status": "did not finish", "reason": reason, **last}


def _format(result: dict) -> str:
    parts = []
    if "seconds" in result:
        parts.append(f"{result['seconds']:8.2f} s")
    if "seconds_to_coefficients" in result and result.get("stage") != "done":
        parts.append(f"(coefficients at {result['seconds_to_coefficients']:.2f} s)")
    if "peak_mib" in result:
        parts.append(f"{result['peak_mib']:7.0f} MiB")
    if "operations" in result:
        parts.append(f"{result['operations']:>12,} ops")
    if "operations_unexpanded" in result:
        parts.append(f"({result['operations_unexpanded']:,} unexpanded)")
    if "operations_after_cse" in result:
        parts.append(f"({result['operations_after_cse']:,} after cse)")
    if "straight_line_operations" in result:
        parts.append(f"({result['straight_line_operations']:,} in the generated code)")
    if "seconds_with_code" in result:
        parts.append(f"(with generated code and text: {result['seconds_with_code']:.2f} s)")
    if result["status"] != "ok":
        parts.append(f"-- did not finish: {result['reason']} (after stage {result.get('stage', 'none')})")
    return "  ".join(parts)


def _ratios(case_results: dict, cap_seconds: float) -> list[str]:
    ours = case_results.get("combistab", {})
    if ours.get("status") != "ok":
        return []
    lines = []
    for path in ("sympy", "symengine"):
        other = case_results.get(path)
        if not other:
            continue
        if "seconds" in other:
            time_text = f"time x{other['seconds'] / ours['seconds']:.1f}"
        else:
            time_text = f"time > x{cap_seconds / ours['seconds']:.0f} (differentiation did not finish)"
        if "seconds_to_coefficients" in other:
            time_text += (
                f", to eqn (2) coefficients x{other['seconds_to_coefficients'] / ours['seconds']:.1f}"
            )
        if "operations" in other:
            size_text = f"size x{other['operations'] / ours['operations']:.1f}"
            if "operations_after_cse" in other:
                size_text += f" (x{other['operations_after_cse'] / ours['operations']:.1f} after cse)"
        else:
            size_text = "size: expanded coefficients not reached"
        lines.append(f"  {path} / combistab: {time_text}, {size_text}")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", nargs="+", default=list(CASES), help="vehicle:order, e.g. a_double:5")
    parser.add_argument("--paths", nargs="+", default=list(PATHS), choices=PATHS)
    parser.add_argument("--cap-seconds", type=float, default=600.0, help="wall-clock cap per naive run")
    parser.add_argument("--memory-gib", type=float, default=16.0, help="resident-memory cap per run")
    parser.add_argument("--save", metavar="FILE", help="also write the results as JSON")
    args = parser.parse_args(argv)
    results = {}
    for case in args.cases:
        stem, order = case.split(":")
        results[case] = {}
        print(f"== {stem}, order {order}", flush=True)
        for path in args.paths:
            result = run_case(
                path, stem, int(order), cap_seconds=args.cap_seconds, memory_gib=args.memory_gib
            )
            results[case][path] = result
            print(f"  {path:<10} {_format(result)}", flush=True)
        for line in _ratios(results[case], args.cap_seconds):
            print(line, flush=True)
    if args.save:
        Path(args.save).write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
