"""Reading a batch's stored runs back (``DIR/runs/*.json`` and ``*.npz``), without rerunning.

JSON null (how NaN and missing values are stored) reads as None, i.e. missing, everywhere in the
report; a record whose document is not a table reads as an empty document.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class StoredRun:
    """One stored run: its record (spec, status, document) and lazily loaded arrays."""

    run_id: str
    study: str
    status: str
    parameters: dict
    document: dict
    wall_seconds: float
    arrays_path: Path | None

    @property
    def reason(self) -> str:
        """Why the run has no (complete) result: the reason of a not-applicable, timed-out or
        inconclusive run (what to change, where there is something), a failed run's error, else ""."""
        return self.document.get("reason") or self.document.get("error") or ""

    def arrays(self) -> dict[str, np.ndarray]:
        """The run's time histories by name ({} if it has none)."""
        if self.arrays_path is None or not self.arrays_path.exists():
            return {}
        with np.load(self.arrays_path) as data:
            return {name: data[name] for name in data.files}

    @property
    def loading(self) -> tuple[str, float] | None:
        """(key, value) of the run's loading override, or None."""
        items = list((self.parameters.get("loading") or {}).items())
        return items[0] if items else None


@dataclass(frozen=True)
class BatchResults:
    """Every stored run of a batch folder, in the batch's order, plus its input files' text."""

    out_dir: Path
    name: str
    description: str
    runs: list[StoredRun]
    scenario_text: str
    vehicle_text: str
    vary_label: str | None = None
    vary_offset: float = 0.0

    def of(self, study: str) -> list[StoredRun]:
        """The runs of one study."""
        return [r for r in self.runs if r.study == study]


def load_batch(out_dir: str | Path) -> BatchResults:
    """Read ``out_dir/batch.json`` and every run it lists."""
    out_dir = Path(out_dir)
    index = json.loads((out_dir / "batch.json").read_text())
    runs = []
    for entry in index["runs"]:
        record = json.loads((out_dir / "runs" / f"{entry['run_id']}.json").read_text())
        npz = out_dir / "runs" / f"{entry['run_id']}.npz"
        runs.append(
            StoredRun(
                run_id=record["run_id"],
                study=record["study"],
                status=record["status"],
                parameters=record.get("parameters") or {},
                document=record["document"] if isinstance(record.get("document"), dict) else {},
                wall_seconds=record.get("wall_seconds") or 0.0,
                arrays_path=npz if npz.exists() else None,
            )
        )
    return BatchResults(
        out_dir=out_dir,
        name=index["scenario"],
        description=index.get("description", ""),
        runs=runs,
        scenario_text=(out_dir / "scenario.toml").read_text(),
        vehicle_text=(out_dir / "vehicle.toml").read_text(),
        vary_label=(index.get("vary") or {}).get("label"),
        vary_offset=(index.get("vary") or {}).get("offset") or 0.0,
    )
