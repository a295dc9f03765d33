"""Running a scenario's runs as a batch: in parallel, resumable, nothing lost or overwritten.

The folder layout and how stored runs are verified: :mod:`._run_store`.

1. Output folder: a new or empty folder, or one of combistab's own batch folders; any other
   non-empty folder is refused (combistab never replaces files it did not write). The folder
   and ``runs/`` are checked writable before any run starts.
2. Each finished run is written atomically (the .npz, then the .json with the .npz's sha256 and
   its own checksum), as soon as it finishes.
3. Running the same batch again skips every run whose stored record is intact, has the same
   digest and has a result; failed runs (an exception, a dead worker) and timed-out ones (their
   wall-clock budget depends on the machine's load, not on the inputs) are run again; damaged
   ones (truncated, edited, not a record) are run again with a warning; diverged, inconclusive
   and not-applicable runs are results and are kept.
4. Parallelism: local worker processes (:mod:`._local_pool`, ``jobs``, default the number of
   cores; ``jobs=1`` runs in this process), or a Dask ``distributed`` scheduler at
   ``scheduler`` (:mod:`._dask_backend`). A run's result does not depend on where it ran.
5. When every run is stored, ``batch.json`` (the index) and ``verdicts.json`` (the batch's
   cross-checks, :mod:`._batch_verdicts`) are written.
6. Ctrl-C: the runs that finished are stored, the interrupted ones are not, and
   ``KeyboardInterrupt`` goes on up (the CLI exits 130); running the batch again resumes.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, TextIO

from ._batch_verdicts import folder_verdicts
from ._dask_backend import WORKER_WAIT_S, connect, run_on_dask
from ._json_output import json_text, write_text_atomic
from ._local_pool import run_in_pool
from ._run_execution import RunOutcome, execute_run
from ._run_store import check_out_folder, prepare_folder, read_stored_run, write_outcome
from ._scenario import RunSpec, Scenario
from ._verdicts import write_verdicts

RERUN_STATUSES = ("failed", "timeout")
"""Stored statuses a resumed batch runs again (point 3 of the module docstring)."""


@dataclass(frozen=True)
class BatchSummary:
    """How a batch went: counts per status, runs skipped as already done, wall time [s], and the
    stored runs found damaged (and run again)."""

    out_dir: Path
    total: int
    skipped: int
    statuses: dict[str, int]
    wall_seconds: float
    damaged: tuple[str, ...] = ()

    @property
    def failed(self) -> int:
        return self.statuses.get("failed", 0)


def stored_record(runs_dir: Path, spec: RunSpec) -> tuple[dict[str, Any] | None, str | None]:
    """``(record, None)`` if the run is done (intact, same digest, a result), else
    ``(None, why it is damaged)`` or ``(None, None)`` (absent, stale, failed or timed out: just
    run it)."""
    record, problem = read_stored_run(runs_dir, spec.run_id)
    if record is None or record["digest"] != spec.digest or record["status"] in RERUN_STATUSES:
        return None, problem
    return record, None


class Progress:
    """A progress bar on ``stream``: runs done, failed, ETA (one line per run when not a TTY)."""

    def __init__(self, total: int, stream: TextIO | None):
        self.total, self.stream = total, stream
        self.done = self.failed = 0
        self.start = time.perf_counter()
        self.tty = bool(stream is not None and getattr(stream, "isatty", lambda: False)())

    def update(self, outcome: RunOutcome) -> None:
        self.done += 1
        self.failed += outcome.status == "failed"
        if self.stream is None:
            return
        elapsed = time.perf_counter() - self.start
        remaining = elapsed / self.done * (self.total - self.done)
        width = 24
        filled = int(width * self.done / max(self.total, 1))
        bar = "#" * filled + "-" * (width - filled)
        line = (
            f"[{bar}] {self.done}/{self.total} done, {self.failed} failed, ETA {remaining:4.0f} s"
            f"  {outcome.run_id}: {outcome.status} ({outcome.wall_seconds:.1f} s)"
        )
        end = "\r" if self.tty and self.done < self.total else "\n"
        print(("\x1b[2K" if self.tty else "") + line, end=end, file=self.stream, flush=True)


def _in_process(specs: list[dict], store: Callable[[RunOutcome], None]) -> None:
    for spec in specs:
        store(execute_run(spec))


def run_batch(
    scenario: Scenario,
    out_dir: str | Path,
    *,
    jobs: int | None = None,
    scheduler: str | None = None,
    worker_wait_s: float = WORKER_WAIT_S,
    progress: TextIO | None = sys.stderr,
) -> BatchSummary:
    """Run every run of ``scenario`` not yet done in ``out_dir`` (see the module docstring).

    Raises :class:`~._problems.InvalidInputError` before any run for a folder that is not
    combistab's or not writable, a bad or unreachable scheduler, one without workers (after
    ``worker_wait_s`` [s]) or with workers running other code.
    """
    start = time.perf_counter()
    if jobs is not None and jobs < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")
    out_dir = Path(out_dir)
    check_out_folder(out_dir)
    specs = scenario.runs()
    by_id = {s.run_id: s for s in specs}
    if len(by_id) != len(specs):  # load_scenario rejects repeated values; this is a bug guard
        raise RuntimeError(f"{scenario.source}: two runs share an identifier")
    with contextlib.ExitStack() as stack:
        client = stack.enter_context(connect(scheduler, worker_wait_s=worker_wait_s)) if scheduler else None
        runs_dir = prepare_folder(
            out_dir, scenario_source=scenario.source, vehicle_path=scenario.vehicle_path, name=scenario.name
        )
        records: dict[str, dict[str, Any]] = {}
        damaged = []
        for spec in specs:
            record, problem = stored_record(runs_dir, spec)
            if record is not None:
                records[spec.run_id] = record
            elif problem is not None:
                damaged.append(spec.run_id)
                print(f"combistab: warning: {problem}; running {spec.run_id} again", file=sys.stderr)
        pending = [s for s in specs if s.run_id not in records]
        bar = Progress(len(pending), progress)
        if progress is not None and len(pending) < len(specs):
            print(
                f"{len(specs) - len(pending)} of {len(specs)} runs already done in {out_dir}", file=progress
            )

        def store(outcome: RunOutcome) -> None:
            records[outcome.run_id] = write_outcome(runs_dir, by_id[outcome.run_id], outcome)
            bar.update(outcome)

        payloads = [asdict(s) for s in pending]
        jobs = jobs or os.cpu_count() or 1
        if client is not None:
            run_on_dask(client, payloads, str(out_dir.resolve()), store)
        elif jobs == 1 or len(payloads) <= 1:
            _in_process(payloads, store)
        else:
            run_in_pool(payloads, jobs, store)
    statuses: dict[str, int] = {}
    index = []
    for spec in specs:
        record = records[spec.run_id]
        statuses[record["status"]] = statuses.get(record["status"], 0) + 1
        index.append(
            {
                "run_id": spec.run_id,
                "study": spec.study,
                "status": record["status"],
                "digest": record["digest"],
                "wall_seconds": record["wall_seconds"],
            }
        )
    summary = BatchSummary(
        out_dir,
        len(specs),
        len(specs) - len(pending),
        statuses,
        time.perf_counter() - start,
        tuple(damaged),
    )
    document = {
        "scenario": scenario.name,
        "description": scenario.description,
        # How reports show the varied key (scenarios._sweep_labels): "d1 = 0.50 m" for cm_x_m + 7.7.
        "vary": scenario.sweep.document(),
        "runs": index,
        "statuses": statuses,
        "skipped": summary.skipped,
        "wall_seconds": summary.wall_seconds,
    }
    write_text_atomic(out_dir / "batch.json", json_text(document))
    # The cross-checks, as the CLI's report writes them: a batch run from Python has them too.
    write_verdicts(out_dir, folder_verdicts(out_dir), name=scenario.name)
    return summary
