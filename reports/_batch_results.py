"""Reading a batch's stored runs back (``DIR/runs/*.json`` and ``*.npz``), without rerunning.

JSON null (how NaN and missing values are stored) reads as None, i.e. missing, everywhere in the
report; a record whose document is not a table reads as an empty document.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from combistab.scenarios import SweepLabel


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
    sweep: SweepLabel = SweepLabel()
    """How the loadings are shown (``loading_text(run, results.sweep)``: "d1 = 0.50 m")."""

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
        sweep=SweepLabel.from_document(index.get("vary")),
    )


TREND_DISCARD_SHARE = 0.1
"""The first tenth of a run is its transient (a kick excites faster modes too): not fitted."""


@dataclass(frozen=True)
class Trend:
    """What a simulated history did: ``word`` ("decays", "grows", "steady", "grows, then steady",
    "decays to a steady cycle", "diverged", "no oscillation"), the growth rate ``sigma_per_s``
    [1/s] of the envelope of the angle that swings most over the run's second half (None without
    4 peaks there), that angle's ``name``, its largest value ``peak`` and its envelope at the end
    ``final`` (the mean of the last three peaks) [rad] (rad/s for r)."""

    word: str
    sigma_per_s: float | None
    name: str
    peak: float | None
    final: float | None = None

    def text(self) -> str:
        """ "grows, sigma +0.0521 1/s, ends at 0.0912" style (what is known of it)."""
        parts = [self.word]
        if self.sigma_per_s is not None:
            parts.append(f"sigma {self.sigma_per_s:+.3g} 1/s")
        if self.final is not None:
            parts.append(f"ends at {self.final:.3g}")
        return ", ".join(parts)


def _envelope_peaks(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Times and heights of the local maxima of |y|."""
    a = np.abs(y)
    inner = np.flatnonzero((a[1:-1] > a[:-2]) & (a[1:-1] >= a[2:])) + 1
    return t[inner], a[inner]


def trend(run: StoredRun) -> Trend:
    """The :class:`Trend` of a stored simulate run (from its arrays; nothing is rerun)."""
    arrays = run.arrays()
    states = run.document.get("states") or []
    t, x = arrays.get("t"), arrays.get("x")
    if t is None or x is None or not len(t) or not states:
        return Trend(run.status.replace("_", " "), None, "-", None)
    names = [s for s in states if s.startswith("phi_")] or ["r"]
    columns = x[:, [states.index(n) for n in names]]
    widest = int(np.argmax(np.max(np.abs(columns), axis=0)))
    name, y = names[widest], columns[:, widest]
    peak = float(np.max(np.abs(y)))
    if run.status == "diverged":
        return Trend("diverged", None, name, peak)
    keep = t >= t[0] + TREND_DISCARD_SHARE * (t[-1] - t[0])
    times, heights = _envelope_peaks(t[keep], y[keep])
    heights_ok = heights > 0
    times, heights = times[heights_ok], heights[heights_ok]
    if len(heights) < 4:
        return Trend("no oscillation", None, name, peak)
    half = times >= times[0] + 0.5 * (times[-1] - times[0])
    sigma = None
    if half.sum() >= 3:
        sigma = float(np.polyfit(times[half], np.log(heights[half]), 1)[0])
    first, last = np.mean(heights[:3]), np.mean(heights[-3:])
    # 5 %: a change of the envelope the eye sees on a plot; below it over the second half, the run
    # has settled (on the straight line's small oscillation at V_c, or on a limit cycle).
    if sigma is not None and abs(sigma) * (times[-1] - times[half][0]) < 0.05:
        word = (
            "grows, then steady"
            if last > 1.05 * first
            else "decays to a steady cycle"
            if last < 0.95 * first
            else "steady"
        )
    elif sigma is not None:
        word = "grows" if sigma > 0 else "decays"
    else:
        word = "grows" if last > first else "decays"
    return Trend(word, sigma, name, peak, float(last))
