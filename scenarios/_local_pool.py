"""Local worker processes for a batch: one run at a time each, and a dead one fails only its run.

:func:`run_in_pool` starts ``jobs`` spawned worker processes (a fresh interpreter each: engines
hold native libraries and callbacks that must not be inherited mid-state through fork) and hands
each one run at a time over a pipe, so it always knows which run a worker was running:

- a worker that dies (``kill -9``, a crash in native code) fails that run only; a fresh worker
  takes its place and the other runs go on (a ``ProcessPoolExecutor`` would break and fail them
  all);
- workers die with the parent: the kernel sends them SIGKILL when it dies (Linux
  ``prctl(PR_SET_PDEATHSIG)``; elsewhere a thread watches the parent's pid), so SIGKILL or
  SIGTERM of ``combistab run`` leaves nothing running;
- workers ignore SIGINT; on Ctrl-C (``KeyboardInterrupt`` in the parent) the results already
  sent are stored, the workers are killed, and the interrupt goes on up (exit 130).
"""

from __future__ import annotations

import ctypes
import multiprocessing
import multiprocessing.connection
import os
import signal
import threading
import time
from collections.abc import Callable

from ._run_execution import RunOutcome, execute_run

PR_SET_PDEATHSIG = 1
"""prctl(2) option: the signal this process gets when its parent dies (Linux)."""

PARENT_POLL_S = 0.5
"""How often a worker without prctl checks that its parent is alive [s]."""


def _watch_parent(parent_pid: int) -> None:
    while os.getppid() == parent_pid:
        time.sleep(PARENT_POLL_S)
    os._exit(1)


def _die_with_parent(parent_pid: int) -> None:
    """Make this process end when ``parent_pid`` (its parent) does, however the parent ends."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) != 0:
            raise OSError(ctypes.get_errno(), "prctl failed")
    except (OSError, AttributeError):  # not Linux: poll instead
        threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True).start()
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os._exit(1)


def _serve(connection: multiprocessing.connection.Connection, parent_pid: int) -> None:
    """A worker's loop: receive a run spec, send back its outcome; ``None`` ends it."""
    _die_with_parent(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and ends the workers
    while True:
        try:
            spec = connection.recv()
        except EOFError:  # the parent closed the pipe
            return
        if spec is None:
            return
        connection.send(execute_run(spec))


def _exit_reason(exit_code: int | None) -> str:
    if exit_code is not None and exit_code < 0:
        try:
            return f"killed by {signal.Signals(-exit_code).name}"
        except ValueError:
            return f"killed by signal {-exit_code}"
    return f"exit code {exit_code}"


class _Worker:
    """One spawned worker process and the run it is running (``spec``, None when idle)."""

    def __init__(self, context):
        self.connection, child = context.Pipe()
        self.process = context.Process(
            target=_serve, args=(child, os.getpid()), name="combistab-worker", daemon=True
        )
        self.process.start()
        child.close()
        self.spec: dict | None = None

    def outcome(self) -> RunOutcome | None:
        """The outcome it sent, or None if it died instead (its pipe closed without one)."""
        try:
            if self.connection.poll():
                return self.connection.recv()
        except (EOFError, OSError):
            pass
        return None

    def stop(self, *, kill: bool) -> None:
        if not kill:
            try:
                self.connection.send(None)
            except OSError:
                kill = True
            self.process.join(timeout=5)
        if self.process.is_alive():
            self.process.kill()
            self.process.join(timeout=5)
        self.connection.close()


def run_in_pool(specs: list[dict], jobs: int, store: Callable[[RunOutcome], None]) -> None:
    """Run every spec on ``jobs`` local worker processes, calling ``store`` with each outcome
    as it arrives (in this process). See the module docstring for what happens on faults."""
    context = multiprocessing.get_context("spawn")
    waiting = list(reversed(specs))
    workers: list[_Worker] = []
    interrupted = True
    try:
        workers = [_Worker(context) for _ in range(min(jobs, len(specs)))]
        while waiting or any(w.spec is not None for w in workers):
            for worker in workers:
                if worker.spec is None and waiting:
                    worker.spec = waiting.pop()
                    try:
                        worker.connection.send(worker.spec)
                    except OSError:  # died while idle: its exit is noticed below
                        pass
            busy = [w for w in workers if w.spec is not None]
            multiprocessing.connection.wait([w.connection for w in busy] + [w.process.sentinel for w in busy])
            for index, worker in enumerate(workers):
                if worker.spec is None:
                    continue
                outcome = worker.outcome()
                if outcome is not None:
                    worker.spec = None
                    store(outcome)
                elif not worker.process.is_alive():
                    spec, reason = worker.spec, _exit_reason(worker.process.exitcode)
                    worker.spec = None
                    worker.stop(kill=True)
                    if waiting:  # a fresh worker takes its place
                        workers[index] = _Worker(context)
                    document = {"error": f"the worker process running it died ({reason})"}
                    store(RunOutcome(spec["run_id"], "failed", document))
        interrupted = False
    finally:
        if interrupted:  # Ctrl-C or an error: keep what finished, then end every worker now
            for worker in workers:
                if worker.spec is not None and (outcome := worker.outcome()) is not None:
                    store(outcome)
        for worker in workers:
            worker.stop(kill=interrupted)
