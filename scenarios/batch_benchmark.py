"""Benchmark of the scenario batches: wall times and the scaling from 1 to N workers.

Prints, each batch run from scratch into a temporary folder (reports not built):

1. ``fig3_boundary`` (100 loadings, predictions only) with 1 and with N workers (goal < 10 s);
2. ``fig5_cases`` (the Fig. 5 threshold and cases in native, exudyn and mujoco) with 1 and with
   N workers (goal < 2 min with 2 workers);

and the speed-up N workers give over one (ideal: N; the batch's longest run bounds it).

Run: ``python -m combistab.scenarios.batch_benchmark [--workers 2] [--only fig3_boundary]``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time

BATCHES = ("fig3_boundary", "fig5_cases")
GOALS_S = {"fig3_boundary": 10.0, "fig5_cases": 120.0}


def _timed_batch(stem: str, jobs: int) -> tuple[float, dict, float]:
    """(wall [s], status counts, longest run [s]) of one cold batch."""
    import json
    from pathlib import Path

    from combistab.scenarios._batch import run_batch
    from combistab.scenarios._bundled import bundled_scenario
    from combistab.scenarios._scenario import load_scenario

    scenario = load_scenario(bundled_scenario(stem))
    with tempfile.TemporaryDirectory(prefix=f"combistab-{stem}-") as folder:
        start = time.perf_counter()
        summary = run_batch(scenario, folder, jobs=jobs, progress=None)
        wall = time.perf_counter() - start
        index = json.loads((Path(folder) / "batch.json").read_text())
    longest = max(r["wall_seconds"] for r in index["runs"])
    return wall, summary.statuses, longest


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--workers", type=int, default=2, help="the parallel case (default 2)")
    parser.add_argument("--only", choices=BATCHES, help="one batch only")
    args = parser.parse_args(argv)
    for stem in [args.only] if args.only else BATCHES:
        results = {}
        for jobs in (1, args.workers):
            wall, statuses, longest = _timed_batch(stem, jobs)
            results[jobs] = wall
            counts = ", ".join(f"{n} {s}" for s, n in sorted(statuses.items()))
            goal = f" (goal < {GOALS_S[stem]:g} s with 2 workers)" if jobs == 2 else ""
            print(f"{stem}, {jobs} worker(s): {wall:.1f} s{goal}; {counts}; longest run {longest:.1f} s")
        print(f"{stem}: speed-up {results[1] / results[args.workers]:.2f}x with {args.workers} workers")
    return 0


if __name__ == "__main__":
    sys.exit(main())
