"""Building a batch's report from its stored runs: verdicts.json, PNG plots, report.md, the .rrd.

Nothing is rerun: everything comes from ``DIR/runs`` (``combistab report DIR``).
"""

from __future__ import annotations

from pathlib import Path

from combistab.scenarios import folder_verdicts, write_verdicts

from ._batch_recording import write_batch_recording
from ._batch_results import load_batch
from ._lateral_report import LATERAL_PLOTS, lateral_markdown
from ._markdown import report_markdown
from ._plots import PLOTS


def build_report(out_dir: str | Path, *, recording: bool = True, report: bool = True) -> list[Path]:
    """Write verdicts.json (always), the plots and report.md (``report``) and ``<scenario>.rrd``
    (``recording``)."""
    results = load_batch(out_dir)
    verdicts = folder_verdicts(results.out_dir)
    written: list[Path] = [write_verdicts(results.out_dir, verdicts, name=results.name)]
    if report:
        plots = []
        for name, plot in {**PLOTS, **LATERAL_PLOTS}.items():
            # A plot writes one PNG, or pages (simulations.png, simulations_2.png, ...), or none.
            paths = plot(results, results.out_dir / name)
            for path in [] if paths is None else paths if isinstance(paths, list) else [paths]:
                plots.append(path.name)
                written.append(path)
        markdown = results.out_dir / "report.md"
        markdown.write_text(report_markdown(results, plots, verdicts, sections=lateral_markdown(results)))
        written.append(markdown)
    if recording:
        written.append(write_batch_recording(results, results.out_dir / f"{results.name}.rrd"))
    return written
