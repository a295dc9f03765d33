"""Rerun recordings, plots and tables of predicted versus simulated results.

So far: :func:`write_run_recording`, a rerun recording (.rrd, with a CSV of its numbers) of one
run (``combistab simulate --rrd FILE``).
"""

from ._run_recording import write_run_recording as write_run_recording

__all__ = ["write_run_recording"]
