"""Running a scenario's runs as a batch: in parallel, resumable, nothing lost.

Output folder (``DIR``)::

    DIR/scenario.toml, DIR/vehicle.toml   copies of the inputs, as run
    DIR/runs/<run_id>.json                 one per finished run: spec, digest, status, document
    DIR/runs/<run_id>.npz                  its time histories (if any)
    DIR/batch.json                         the index: every run's status, wall time, and totals

1. Each finished run is written atomically (a temporary file renamed into place; the .npz before
   the .json, so a .json always has its arrays).
2. Running the same batch again skips every run whose .json has the same digest and did not
   fail; failed runs (an exception) are retried; diverged and timed-out runs are results.
3. Parallelism: a local process pool of ``jobs`` workers (default: the number of cores), or a
   Dask ``distributed`` scheduler at ``scheduler`` (an address like tcp://host:8786). ``jobs=1``
   runs in this process. A run's result does not depend on where it ran.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TextIO

import numpy as np

from ._run_execution import RunOutcome, execute_run
from ._scenario import RunSpec, Scenario


@dataclass(frozen=True)
class BatchSummary:
    """How a batch went: counts per status, runs skipped as already done, wall time [s]."""

    out_dir: Path
    total: int
    skipped: int
    statuses: dict[str, int]
    wall_seconds: float

    @property
    def failed(self) -> int:
        return self.statuses.get("failed", 0)


def _write_atomic(path: Path, write: Callable[[Path], None]) -> None:
    descriptor, temporary = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    os.close(descriptor)
    try:
        write(Path(temporary))
        os.replace(temporary, path)
    finally:
        if os.path.exists(temporary):
            os.remove(temporary)


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, complex):
        return [value.real, value.imag]
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def write_outcome(runs_dir: Path, spec: RunSpec, outcome: RunOutcome) -> None:
    """Store one finished run (arrays first, then the JSON that marks it done)."""
    stale = runs_dir / f"{spec.run_id}.npz"
    if not outcome.arrays and stale.exists():
        stale.unlink()  # an earlier attempt's arrays do not belong to this result
    if outcome.arrays:

        def save_arrays(temporary: Path) -> None:
            with open(temporary, "wb") as handle:
                np.savez_compressed(handle, **outcome.arrays)

        _write_atomic(runs_dir / f"{spec.run_id}.npz", save_arrays)
    record = {
        "run_id": spec.run_id,
        "study": spec.study,
        "digest": spec.digest,
        "parameters": spec.parameters,
        "status": outcome.status,
        "wall_seconds": outcome.wall_seconds,
        "document": outcome.document,
    }
    text = json.dumps(record, indent=1, default=_json_default, allow_nan=True)
    _write_atomic(runs_dir / f"{spec.run_id}.json", lambda temporary: temporary.write_text(text))


def stored_record(runs_dir: Path, spec: RunSpec) -> dict | None:
    """The stored record of a run if it is done (same digest, not failed), else None."""
    path = runs_dir / f"{spec.run_id}.json"
    if not path.exists():
        return None
    try:
        record = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None
    if record.get("digest") != spec.digest or record.get("status") == "failed":
        return None
    return record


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


def _result_or_failure(future, spec: dict) -> RunOutcome:
    """The future's outcome; a worker that died (or a lost connection) fails only its run."""
    try:
        return future.result()
    except Exception as error:  # noqa: BLE001 - recorded as a failed run, retried on the next batch
        document = {"error": f"the worker running it failed: {type(error).__name__}: {error}"}
        return RunOutcome(spec["run_id"], "failed", document)


def _in_process(specs: list[dict]) -> Iterable[RunOutcome]:
    for spec in specs:
        yield execute_run(spec)


def _process_pool(specs: list[dict], jobs: int) -> Iterable[RunOutcome]:
    import multiprocessing

    # spawn: a fresh interpreter per worker (engines hold native libraries and callbacks that
    # must not be inherited mid-state through fork).
    with ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = {pool.submit(execute_run, spec): spec for spec in specs}
        for future in as_completed(futures):
            yield _result_or_failure(future, futures[future])


def _dask(specs: list[dict], address: str) -> Iterable[RunOutcome]:
    from distributed import Client
    from distributed import as_completed as dask_completed

    with Client(address) as client:
        futures = client.map(execute_run, specs, pure=False, key=[f"combistab-{s['run_id']}" for s in specs])
        by_future = dict(zip(futures, specs, strict=True))
        for future in dask_completed(futures):
            yield _result_or_failure(future, by_future[future])


def run_batch(
    scenario: Scenario,
    out_dir: str | Path,
    *,
    jobs: int | None = None,
    scheduler: str | None = None,
    progress: TextIO | None = sys.stderr,
) -> BatchSummary:
    """Run every run of ``scenario`` not yet done in ``out_dir`` (see the module docstring)."""
    start = time.perf_counter()
    out_dir = Path(out_dir)
    runs_dir = out_dir / "runs"
    runs_dir.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(scenario.source, out_dir / "scenario.toml")
    shutil.copyfile(scenario.vehicle_path, out_dir / "vehicle.toml")
    specs = scenario.runs()
    by_id = {s.run_id: s for s in specs}
    if len(by_id) != len(specs):  # load_scenario rejects repeated values; this is a bug guard
        raise RuntimeError(f"{scenario.source}: two runs share an identifier")
    pending = [s for s in specs if stored_record(runs_dir, s) is None]
    payloads = [asdict(s) for s in pending]
    bar = Progress(len(pending), progress)
    if progress is not None and len(pending) < len(specs):
        print(f"{len(specs) - len(pending)} of {len(specs)} runs already done in {out_dir}", file=progress)
    jobs = jobs or os.cpu_count() or 1
    if scheduler:
        outcomes = _dask(payloads, scheduler)
    elif jobs == 1 or len(payloads) <= 1:
        outcomes = _in_process(payloads)
    else:
        outcomes = _process_pool(payloads, min(jobs, len(payloads)))
    for outcome in outcomes:
        write_outcome(runs_dir, by_id[outcome.run_id], outcome)
        bar.update(outcome)
    statuses: dict[str, int] = {}
    index = []
    for spec in specs:
        record = json.loads((runs_dir / f"{spec.run_id}.json").read_text())
        statuses[record["status"]] = statuses.get(record["status"], 0) + 1
        index.append(
            {
                "run_id": spec.run_id,
                "study": spec.study,
                "status": record["status"],
                "wall_seconds": record["wall_seconds"],
            }
        )
    summary = BatchSummary(
        out_dir, len(specs), len(specs) - len(pending), statuses, time.perf_counter() - start
    )
    document = {
        "scenario": scenario.name,
        "description": scenario.description,
        # How reports show the varied key: label (value + offset), e.g. d1 [m] = cm_x_m + 7.7.
        "vary": {"key": scenario.vary_key, "label": scenario.vary_label, "offset": scenario.vary_offset},
        "runs": index,
        "statuses": statuses,
        "skipped": summary.skipped,
        "wall_seconds": summary.wall_seconds,
    }
    _write_atomic(
        out_dir / "batch.json", lambda temporary: temporary.write_text(json.dumps(document, indent=1))
    )
    return summary
