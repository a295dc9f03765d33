"""Child processes that end with their parent, however the parent ends (``kill -9`` included).

On Linux the kernel does it: ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` in the child makes the kernel
send it SIGKILL when the thread that started it ends. Elsewhere :func:`die_with_parent` starts a
thread that polls the parent's pid (an ``exec``'d program such as AUTO gets nothing there).

- :func:`die_with_parent` is for a Python child (a batch worker), called first thing in it;
- :func:`pdeathsig_preexec` is a ``preexec_fn`` for ``subprocess.Popen`` (AUTO's executable):
  it runs in the forked child before ``exec``, and the death signal survives the ``exec``.
"""

from __future__ import annotations

import ctypes
import os
import signal
import threading
import time
from collections.abc import Callable

PR_SET_PDEATHSIG = 1
"""prctl(2) option: the signal this process gets when its parent dies (Linux)."""

PARENT_POLL_S = 0.5
"""How often a child without prctl checks that its parent is alive [s]."""


def _prctl():
    """libc's ``prctl``, or None where there is none (not Linux)."""
    try:
        return ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None


def _set_death_signal(prctl) -> bool:
    """Ask for SIGKILL at the parent's death; False if this system cannot."""
    return prctl is not None and prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0


def _watch_parent(parent_pid: int) -> None:
    while os.getppid() == parent_pid:
        time.sleep(PARENT_POLL_S)
    os._exit(1)


def die_with_parent(parent_pid: int) -> None:
    """Make this (Python) process end when ``parent_pid``, its parent, does."""
    if not _set_death_signal(_prctl()):  # not Linux: poll instead
        threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True).start()
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os._exit(1)


def pdeathsig_preexec() -> Callable[[], None]:
    """A ``preexec_fn`` that makes the started program die with the process starting it (Linux;
    a no-op elsewhere). libc is looked up here, in the parent, so that the forked child only
    makes the one system call."""
    prctl, parent_pid = _prctl(), os.getpid()

    def preexec() -> None:
        if _set_death_signal(prctl) and os.getppid() != parent_pid:
            os._exit(1)  # the parent died between fork and prctl

    return preexec
