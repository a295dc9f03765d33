"""A batch folder on disk: which folders combistab may write into, and its stored runs, verified.

Layout (``DIR``)::

    DIR/.combistab-batch                   marks the folder as combistab's (written first)
    DIR/scenario.toml, DIR/vehicle.toml    copies of the inputs, as run
    DIR/runs/<run_id>.json                 one per finished run: spec, digest, status, document,
                                           the sha256 of its .npz and of the record itself
    DIR/runs/<run_id>.npz                  its time histories (if any)
    DIR/batch.json                         the index: every run's status, digest, wall time,
                                           and totals; removed when a batch starts, written
                                           when it ends (so it never describes a mixed folder)

Every file is written atomically (a temporary file renamed into place), the .npz before the
.json. On resume a stored run is trusted only if its record parses, is complete, matches its own
checksum, and its .npz matches the sha256 the record gives: anything else (a truncated .npz, a
record that is ``[]``, an edited document) is damaged, and the batch runs it again.
"""

from __future__ import annotations

import hashlib
import json
import math
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from ._json_output import json_ready, json_text, write_atomic, write_text_atomic
from ._problems import InvalidInputError
from ._run_execution import NOT_APPLICABLE, RunOutcome
from ._scenario import RunSpec

MARKER = ".combistab-batch"
"""The file that makes a folder a combistab batch folder (see :func:`check_out_folder`)."""

STATUSES = ("completed", "diverged", "timeout", "inconclusive", "failed", NOT_APPLICABLE)
"""Every status a stored run may have (``inconclusive``: a search that ended without its answer
for a reason a rerun would not change, e.g. a Fig. 5 bisection whose runs were too short)."""

RECORD_KEYS = (
    "run_id",
    "study",
    "digest",
    "parameters",
    "status",
    "wall_seconds",
    "document",
    "arrays_sha256",
    "checksum",
)


def is_batch_folder(out_dir: Path) -> bool:
    """Whether ``out_dir`` holds combistab's marker (or, from before the marker, a batch index)."""
    if (out_dir / MARKER).is_file():
        return True
    try:
        index = json.loads((out_dir / "batch.json").read_text())
    except (OSError, UnicodeDecodeError, ValueError):
        return False
    return isinstance(index, dict) and isinstance(index.get("runs"), list)


def check_out_folder(out_dir: Path) -> None:
    """Refuse an output folder combistab did not make: it never overwrites the user's files.

    A folder that does not exist yet, an empty one, or a combistab batch folder is fine.
    """
    if not out_dir.exists():
        return
    if not out_dir.is_dir():
        raise InvalidInputError(f"--out {out_dir}: is a file, not a folder")
    if is_batch_folder(out_dir):
        return
    if any(out_dir.iterdir()):
        raise InvalidInputError(
            f"--out {out_dir}: not empty and not a combistab batch folder (no {MARKER}); combistab "
            "writes only into a new or empty folder or one of its own batch folders, so that it "
            "never replaces your files: choose another --out"
        )


def _check_writable(folder: Path) -> None:
    try:
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as error:
        raise InvalidInputError(
            f"--out {folder}: cannot write there ({error.strerror or error}); nothing was run"
        ) from None


def prepare_folder(out_dir: Path, *, scenario_source: Path, vehicle_path: Path, name: str) -> Path:
    """Create (or reuse) the batch folder, check that it and ``runs/`` are writable before any
    work, mark it, and copy the inputs; returns ``runs/``."""
    check_out_folder(out_dir)
    runs_dir = out_dir / "runs"
    try:
        runs_dir.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise InvalidInputError(
            f"--out {out_dir}: cannot create {runs_dir} ({error.strerror or error}); nothing was run"
        ) from None
    _check_writable(out_dir)
    _check_writable(runs_dir)
    write_text_atomic(out_dir / MARKER, json_text({"scenario": name}))
    # The index describes a finished batch: from now until this one ends, the folder may hold
    # runs of two versions of the inputs, and `combistab report` must refuse it.
    (out_dir / "batch.json").unlink(missing_ok=True)
    # Likewise the verdicts: they are those of the previous batch until this one writes its own.
    (out_dir / "verdicts.json").unlink(missing_ok=True)
    for source, copy in ((scenario_source, "scenario.toml"), (vehicle_path, "vehicle.toml")):
        target = out_dir / copy
        if target.exists() and target.samefile(source):  # run from the batch folder's own copy
            continue
        write_atomic(target, lambda temporary, source=source: shutil.copyfile(source, temporary))
    return runs_dir


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _checksum(record: dict[str, Any]) -> str:
    """sha256 of a record's canonical JSON, without its own ``checksum`` entry."""
    body = {k: v for k, v in record.items() if k != "checksum"}
    text = json.dumps(json_ready(body), sort_keys=True, allow_nan=False, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def write_outcome(runs_dir: Path, spec: RunSpec, outcome: RunOutcome) -> dict[str, Any]:
    """Store one finished run (arrays first, then the JSON that marks it done); its record."""
    npz = runs_dir / f"{spec.run_id}.npz"
    arrays_sha256 = None
    if outcome.arrays:
        digests = []

        def save_arrays(temporary: Path) -> None:
            with open(temporary, "wb") as handle:
                np.savez_compressed(handle, **outcome.arrays)
            digests.append(_sha256(temporary))

        write_atomic(npz, save_arrays)
        arrays_sha256 = digests[0]
    elif npz.exists():
        npz.unlink()  # an earlier attempt's arrays do not belong to this result
    record = json_ready(
        {
            "run_id": spec.run_id,
            "study": spec.study,
            "digest": spec.digest,
            "parameters": spec.parameters,
            "status": outcome.status,
            "wall_seconds": outcome.wall_seconds,
            "document": outcome.document,
            "arrays_sha256": arrays_sha256,
        }
    )
    record["checksum"] = _checksum(record)
    write_text_atomic(runs_dir / f"{spec.run_id}.json", json_text(record))
    return record


def read_stored_run(runs_dir: Path, run_id: str) -> tuple[dict[str, Any] | None, str | None]:
    """``(record, None)`` for an intact stored run, ``(None, why)`` for a damaged one, and
    ``(None, None)`` if there is none."""
    path = runs_dir / f"{run_id}.json"
    if not path.exists():
        return None, None
    try:
        record = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as error:
        return None, f"{path}: unreadable ({type(error).__name__}: {error})"
    if not isinstance(record, dict):
        return None, f"{path}: not a run record (a JSON {type(record).__name__})"
    missing = [key for key in RECORD_KEYS if key not in record]
    if missing:
        return None, f"{path}: incomplete record (no {', '.join(missing)})"
    if record["checksum"] != _checksum(record):
        return None, f"{path}: its content does not match its checksum (changed or damaged)"
    wall = record["wall_seconds"]
    well_formed = (
        record["run_id"] == run_id
        and record["status"] in STATUSES
        and isinstance(record["document"], dict)
        and isinstance(record["parameters"], dict)
        and isinstance(wall, int | float)
        and math.isfinite(wall)
    )
    if not well_formed:
        return None, f"{path}: malformed record"
    npz = path.with_suffix(".npz")
    if record["arrays_sha256"] is not None:
        if not npz.is_file():
            return None, f"{path}: its arrays {npz.name} are missing"
        if _sha256(npz) != record["arrays_sha256"]:
            return None, f"{npz}: does not match the sha256 in {path.name} (truncated or changed)"
    return record, None


def damaged_runs(out_dir: Path) -> list[str]:
    """Why the batch folder cannot be reported on as it is: its index or stored runs, damaged or
    missing (empty if every run the index lists is intact)."""
    index_path = out_dir / "batch.json"
    try:
        index = json.loads(index_path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as error:
        return [f"{index_path}: unreadable ({type(error).__name__}: {error})"]
    entries = index.get("runs") if isinstance(index, dict) else None
    if not isinstance(entries, list) or not all(
        isinstance(e, dict) and isinstance(e.get("run_id"), str) for e in entries
    ):
        return [f"{index_path}: not a batch index (no list of runs)"]
    problems = []
    for entry in entries:
        record, problem = read_stored_run(out_dir / "runs", entry["run_id"])
        path = out_dir / "runs" / f"{entry['run_id']}.json"
        if problem is not None:
            problems.append(problem)
        elif record is None:
            problems.append(f"{path}: missing")
        elif record["digest"] != entry.get("digest"):  # a run of other inputs than the index's
            problems.append(
                f"{path}: not the run the index lists (digest {record['digest']}, "
                f"index {entry.get('digest')})"
            )
    return problems
