"""Benchmark of the predictions, after derivation (the generated code is loaded once).

Prints medians over repeated runs of:

1. one prediction point (V_c, omega, growth slope, K3, amplitude coefficients) of the default
   tractor-semitrailer at order 3 (goal < 50 ms);
2. a 100-point stability boundary V_c(d1) and K3 along it (semitrailer mass-centre position,
   ``units[1].cm_x_m`` from -7.2 to -5.0 m) (goal < 10 s);
3. one order-5 prediction point (adds K5 and the fold) of the A-double (goal < 1 s).

Run: ``python -m combistab.derive.prediction_benchmark [--repeat 7]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import numpy as np


def _median_seconds(function, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main(argv: list[str] | None = None) -> int:
    from combistab.derive import LoadingSweep, derive, predict
    from combistab.scenarios import bundled_vehicle, load_vehicle

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=7, help="runs per figure (the median is printed)")
    args = parser.parse_args(argv)

    default = load_vehicle(bundled_vehicle())
    order3 = derive(default, order=3)
    seconds = _median_seconds(lambda: predict(default, order=3, derivation=order3), args.repeat)
    print(f"one prediction point, tractor-semitrailer, order 3: {seconds * 1e3:.1f} ms (goal < 50 ms)")

    sweep = LoadingSweep(bundled_vehicle(), "units[1].cm_x_m", order=3)
    values = np.linspace(-7.2, -5.0, 100)
    seconds = _median_seconds(lambda: sweep.sweep(values), max(1, args.repeat // 3))
    print(f"100-point stability boundary with K3, tractor-semitrailer: {seconds:.2f} s (goal < 10 s)")

    double = load_vehicle(bundled_vehicle("a_double"))
    order5 = derive(double, order=5)
    seconds = _median_seconds(lambda: predict(double, order=5, derivation=order5), args.repeat)
    print(f"one order-5 prediction point, A-double: {seconds:.3f} s (goal < 1 s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
