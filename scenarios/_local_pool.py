"""Local worker processes for a batch: one run at a time each, and a dead one fails only its run.

:func:`run_in_pool` starts ``jobs`` spawned worker processes (a fresh interpreter each: engines
hold native libraries and callbacks that must not be inherited mid-state through fork) and hands
each one run at a time over a pipe, so it always knows which run a worker was running:

- a worker that dies (``kill -9``, a crash in native code) fails that run only; a fresh worker
  takes its place and the other runs go on (a ``ProcessPoolExecutor`` would break and fail them
  all);
- workers die with the parent, however it ends (:func:`~combistab.engines._child_process.
  die_with_parent`), and AUTO dies with its worker the same way;
- the pool has a private temporary folder (the workers' ``TMPDIR``: AUTO's folders go there),
  removed when the pool ends, so that nothing a killed worker left stays behind; should this
  process be killed (SIGKILL), a small janitor process removes it then;
- workers ignore SIGINT; on Ctrl-C (``KeyboardInterrupt`` in the parent) or any other error the
  outcomes already sent are stored, the workers get SIGTERM (they exit through their ``finally``
  blocks: AUTO killed, folders removed) and SIGKILL after :data:`STOP_GRACE_S`, and the
  interrupt goes on up (exit 130).

An outcome is read with SIGINT and SIGTERM deferred (:func:`_interrupts_deferred`), so an
interrupt never lands in the middle of one (a half-read stream would be read again as a message:
a hang, or garbage); the interrupt is taken as soon as the outcome is complete. Should a read be
cut off all the same, that worker's stream is never read again.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import multiprocessing.connection
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable

from combistab.engines._child_process import die_with_parent

from ._run_execution import RunOutcome, execute_run

STOP_GRACE_S = 1.0
"""How long stopped workers get, all together, to exit through their ``finally`` blocks [s]."""

REMOVE_TRIES = 20
"""Attempts at removing the pool's temporary folder, :data:`REMOVE_PAUSE_S` apart (a killed
worker's AUTO process may still be finishing a write while it dies)."""

REMOVE_PAUSE_S = 0.02
"""The pause between two attempts at removing the pool's temporary folder [s]."""

_DEFERRED = (signal.SIGINT, signal.SIGTERM)


def _terminate(signum, frame) -> None:
    """A worker's SIGTERM handler: exit (128 + 15) through the ``finally`` blocks."""
    raise SystemExit(128 + signum)


def _serve(connection: multiprocessing.connection.Connection, parent_pid: int, temporary: str) -> None:
    """A worker's loop: receive a run spec, send back its outcome; ``None`` ends it.

    Temporary files go to ``temporary`` (the pool's folder); SIGTERM exits through the
    ``finally`` blocks of the run in progress."""
    die_with_parent(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and ends the workers
    signal.signal(signal.SIGTERM, _terminate)
    os.environ["TMPDIR"] = temporary  # for AUTO's compilers too
    tempfile.tempdir = temporary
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


@contextlib.contextmanager
def _interrupts_deferred():
    """SIGINT and SIGTERM, where Python handles them, are noted during the block and handed to
    their handlers once it ends (Ctrl-C raises there). Python runs handlers in the main thread
    only, whichever thread the kernel delivered the signal to, so swapping the handlers defers
    them where blocking them in this thread (``pthread_sigmask``) would not: numpy's threads
    would take them."""
    if threading.current_thread() is not threading.main_thread():  # no handler runs here anyway
        yield
        return
    noted: list[int] = []
    previous = {s: signal.getsignal(s) for s in _DEFERRED}
    previous = {s: handler for s, handler in previous.items() if callable(handler)}
    for signum in previous:
        signal.signal(signum, lambda signum, frame: noted.append(signum))
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        for signum in dict.fromkeys(noted):
            previous[signum](signum, None)


class _Worker:
    """One spawned worker process, the run it is running (``spec``, None when idle) and the
    outcome received for it but not yet stored (``received``)."""

    def __init__(self, context, temporary: str):
        self.connection, child = context.Pipe()
        self.process = context.Process(
            target=_serve, args=(child, os.getpid(), temporary), name="combistab-worker", daemon=True
        )
        self.process.start()
        child.close()
        self.spec: dict | None = None
        self.received: RunOutcome | None = None
        self.broken = False  # a read was cut off: what follows in the stream is no message

    def receive(self) -> bool:
        """Read the outcome it sent, if one is there, into ``received``; False if none is (it
        died instead: its pipe closed without one)."""
        if self.broken:
            return False
        with _interrupts_deferred():
            self.broken = True  # until the read is complete
            try:
                if self.connection.poll():
                    self.received = self.connection.recv()
            except (EOFError, OSError):
                self.received = None
            self.broken = False
        return self.received is not None

    def stop(self) -> None:
        """Ask it to end after its run (the batch is done) and wait for it."""
        try:
            self.connection.send(None)
        except OSError:
            pass
        self.process.join(timeout=5)
        self.kill()

    def kill(self) -> None:
        if self.process.is_alive():
            self.process.kill()
            self.process.join(timeout=5)
        self.connection.close()


def _terminate_all(workers: list[_Worker]) -> None:
    """SIGTERM to every worker, :data:`STOP_GRACE_S` in all to exit, then SIGKILL."""
    for worker in workers:
        if worker.process.is_alive():
            worker.process.terminate()
    deadline = time.monotonic() + STOP_GRACE_S
    for worker in workers:
        worker.process.join(timeout=max(0.0, deadline - time.monotonic()))
    for worker in workers:
        worker.kill()


def _remove(folder: str) -> None:
    for _ in range(REMOVE_TRIES):
        shutil.rmtree(folder, ignore_errors=True)
        if not os.path.exists(folder):
            return
        time.sleep(REMOVE_PAUSE_S)


_JANITOR = """
import os, shutil, sys, time
sys.stdin.buffer.read()  # until the pool closes it, or its process dies (SIGKILL included)
for _ in range(50):  # 2.5 s at most: the dead workers' AUTO processes are ending meanwhile
    shutil.rmtree(sys.argv[1], ignore_errors=True)
    if not os.path.exists(sys.argv[1]):
        break
    time.sleep(0.05)
"""


def _janitor(folder: str) -> subprocess.Popen:
    """A tiny process that removes ``folder`` once this one closes its stdin or dies, however
    (in its own session, so that a terminal's Ctrl-C does not end it first)."""
    return subprocess.Popen(
        [sys.executable, "-I", "-S", "-c", _JANITOR, folder],
        stdin=subprocess.PIPE,
        start_new_session=True,
    )


def run_in_pool(specs: list[dict], jobs: int, store: Callable[[RunOutcome], None]) -> None:
    """Run every spec on ``jobs`` local worker processes, calling ``store`` with each outcome
    as it arrives (in this process). See the module docstring for what happens on faults."""
    context = multiprocessing.get_context("spawn")
    waiting = list(reversed(specs))
    workers: list[_Worker] = []
    temporary = tempfile.mkdtemp(prefix="combistab-pool-")
    janitor = _janitor(temporary)
    interrupted = True
    try:
        workers = [_Worker(context, temporary) for _ in range(min(jobs, len(specs)))]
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
                if worker.receive():
                    store(worker.received)
                    worker.spec = worker.received = None
                elif not worker.process.is_alive():
                    spec, reason = worker.spec, _exit_reason(worker.process.exitcode)
                    worker.spec = None
                    worker.kill()
                    if waiting:  # a fresh worker takes its place
                        workers[index] = _Worker(context, temporary)
                    document = {"error": f"the worker process running it died ({reason})"}
                    store(RunOutcome(spec["run_id"], "failed", document))
        interrupted = False
    finally:
        try:
            if interrupted:  # Ctrl-C, SIGTERM or an error: keep what finished, then end every worker
                with _interrupts_deferred():
                    for worker in workers:
                        if worker.spec is None:
                            continue
                        try:
                            if worker.received is not None or worker.receive():
                                store(worker.received)  # again if the interrupt cut it short
                        except Exception:  # noqa: BLE001 - a run not kept; the interrupt goes on up
                            pass
                        worker.spec = worker.received = None
                    _terminate_all(workers)
            else:
                for worker in workers:
                    worker.stop()
        finally:
            _remove(temporary)
            janitor.stdin.close()
            janitor.wait(timeout=5)
