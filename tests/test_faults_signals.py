"""Signals to real `combistab` processes: nothing hangs, nothing is orphaned, nothing is left.

Each test gives its subprocess a private TMPDIR (a tmp_path folder), so that AUTO's folders
(``combistab-auto-*``) and the pool's (``combistab-pool-*``) of this test alone are looked at,
and AUTO processes are told from other agents' by their working folder inside it.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from combistab.scenarios import bundled_vehicle
from test_faults_batch import DaskCluster, _package_copy_with_other_derive
from test_faults_batch import _long_scenario as long_scenario

psutil = pytest.importorskip("psutil")

VEHICLE = Path(bundled_vehicle())
COMBISTAB = [sys.executable, "-m", "combistab.scenarios"]

SPEED_RANGE = "1:100000"
"""The widest speed range allowed [m/s]: AUTO's straight-line run over it takes about 9 s here
(measured 8.8 s), so an AUTO process that outlives a killed parent is still seen running."""

DEATH_WAIT_S = 3.0
"""How long an AUTO process whose parent died may take to end [s]: the kernel's SIGKILL
(PR_SET_PDEATHSIG) ends it at once; an orphan would run on for several more seconds."""

EXIT_BOUND_S = 2.0
"""The issue's bound on how long Ctrl-C (and SIGTERM) may take to end a command [s]."""


def _start(arguments: list[str], tmp: Path) -> subprocess.Popen:
    tmp.mkdir(parents=True, exist_ok=True)
    return subprocess.Popen(
        [*COMBISTAB, *arguments],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=os.environ | {"TMPDIR": str(tmp)},
        start_new_session=True,  # its own group: leftovers can be found and ended by the test
    )


def _auto_processes(tmp: Path) -> list:
    """Running AUTO executables whose working folder is inside ``tmp`` (this test's)."""
    found = []
    for process in psutil.process_iter(["name", "cwd"]):
        with contextlib.suppress(psutil.Error):
            if process.info["name"] == "combistab.exe" and (process.info["cwd"] or "").startswith(str(tmp)):
                found.append(process)
    return found


def _processes_naming(tmp: Path) -> list:
    """Processes with ``tmp`` in their command line (the pool's janitor is one)."""
    found = []
    for process in psutil.process_iter(["cmdline"]):
        with contextlib.suppress(psutil.Error, TypeError):
            if any(str(tmp) in part for part in process.info["cmdline"]):
                found.append(process)
    return found


def _leftovers(tmp: Path) -> list[str]:
    return sorted(p.name for p in tmp.iterdir() if p.name.startswith("combistab-"))


def _wait_for(predicate, what: str, timeout_s: float = 120.0):
    deadline = time.monotonic() + timeout_s
    while not (value := predicate()):
        assert time.monotonic() < deadline, f"no {what} after {timeout_s} s"
        time.sleep(0.05)
    return value


def _end(process: subprocess.Popen, tmp: Path) -> None:
    """End whatever this test started and left running (only when the test already failed)."""
    if process.poll() is None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)
    process.communicate(timeout=30)
    for leftover in _auto_processes(tmp):
        with contextlib.suppress(psutil.Error):
            leftover.kill()


def _workers_of(process: subprocess.Popen) -> list:
    return [c for c in psutil.Process(process.pid).children() if "spawn_main" in " ".join(c.cmdline())]


def _wchan(process) -> str:
    """Where in the kernel a process waits (``do_signal_stop`` when stopped, ``0`` running)."""
    return Path(f"/proc/{process.pid}/wchan").read_text()


def _stored(out: Path) -> dict[str, str]:
    runs = out / "runs"
    return {p.stem: json.loads(p.read_text())["status"] for p in runs.glob("*.json")} if runs.exists() else {}


def _cycles_scenario(folder: Path) -> Path:
    """A predict run (about 1 s) and a cycles run over :data:`SPEED_RANGE`."""
    path = folder / "auto.toml"
    path.write_text(
        textwrap.dedent(
            f"""
            name = "auto"
            vehicle = "{VEHICLE}"
            [predict]
            orders = [3]
            [cycles]
            speed_range_mps = [{SPEED_RANGE.replace(":", ", ")}]
            [outputs]
            recording = false
            report = false
            """
        )
    )
    return path


@pytest.mark.slow
def test_sigterm_to_cycles_kills_auto_and_removes_its_folder(tmp_path):
    tmp = tmp_path / "tmp"
    command = _start(["cycles", str(VEHICLE), "--speed-range", SPEED_RANGE], tmp)
    try:
        _wait_for(lambda: _auto_processes(tmp), "AUTO process")
        start = time.monotonic()
        command.send_signal(signal.SIGTERM)
        _, stderr = command.communicate(timeout=60)
        elapsed = time.monotonic() - start
    finally:
        _end(command, tmp)
    assert command.returncode == 143, stderr  # 128 + SIGTERM, as a shell reports it
    assert "combistab: terminated (SIGTERM)" in stderr and "Traceback" not in stderr
    assert elapsed < EXIT_BOUND_S
    assert _auto_processes(tmp) == []  # AUTO is killed and waited for before the exit
    assert _leftovers(tmp) == []


@pytest.mark.slow
def test_sigkill_to_cycles_leaves_no_auto_running(tmp_path):
    # Nothing runs in a process killed by SIGKILL: its folder stays, but AUTO dies with it.
    tmp = tmp_path / "tmp"
    command = _start(["cycles", str(VEHICLE), "--speed-range", SPEED_RANGE], tmp)
    try:
        (auto,) = _wait_for(lambda: _auto_processes(tmp), "AUTO process")
        command.send_signal(signal.SIGKILL)
        command.communicate(timeout=60)
        _, alive = psutil.wait_procs([auto], timeout=DEATH_WAIT_S)
    finally:
        _end(command, tmp)
    assert alive == []


@pytest.mark.slow
@pytest.mark.parametrize(("parent_signal", "exit_code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_to_a_pool_batch_kills_auto_in_a_worker_and_removes_the_folders(
    tmp_path, parent_signal, exit_code
):
    tmp, out = tmp_path / "tmp", tmp_path / "out"
    batch = _start(["run", str(_cycles_scenario(tmp_path)), "--out", str(out), "--jobs", "2"], tmp)
    try:
        _wait_for(lambda: _auto_processes(tmp), "AUTO process")
        start = time.monotonic()
        batch.send_signal(parent_signal)  # to the batch alone, as `kill -INT PID` does
        _, stderr = batch.communicate(timeout=60)
        elapsed = time.monotonic() - start
    finally:
        _end(batch, tmp)
    assert batch.returncode == exit_code, stderr
    assert "Traceback" not in stderr
    assert elapsed < EXIT_BOUND_S
    # The worker got SIGTERM, killed AUTO and removed its folder; the pool removed its own.
    assert _auto_processes(tmp) == [] and _processes_naming(tmp) == []
    assert _leftovers(tmp) == []
    assert "cycles__" not in " ".join(_stored(out))  # nothing stored for the interrupted run


@pytest.mark.slow
def test_a_killed_worker_takes_its_auto_and_its_folder_with_it(tmp_path):
    tmp, out = tmp_path / "tmp", tmp_path / "out"
    batch = _start(["run", str(_cycles_scenario(tmp_path)), "--out", str(out), "--jobs", "2"], tmp)
    try:
        (auto,) = _wait_for(lambda: _auto_processes(tmp), "AUTO process")
        auto.parent().kill()  # kill -9 of the worker running AUTO
        _, alive = psutil.wait_procs([auto], timeout=DEATH_WAIT_S)
        _, stderr = batch.communicate(timeout=120)
    finally:
        _end(batch, tmp)
    assert alive == []
    assert batch.returncode == 1, stderr  # its run failed (retried by the next run)
    assert sorted(_stored(out).values()) == ["completed", "failed"]
    assert _leftovers(tmp) == []  # the dead worker's AUTO folder went with the pool's folder


@pytest.mark.slow
def test_sigkill_to_a_pool_batch_leaves_no_auto_running(tmp_path):
    tmp = tmp_path / "tmp"
    scenario = _cycles_scenario(tmp_path)
    batch = _start(["run", str(scenario), "--out", str(tmp_path / "out"), "--jobs", "2"], tmp)
    try:
        (auto,) = _wait_for(lambda: _auto_processes(tmp), "AUTO process")
        batch.send_signal(signal.SIGKILL)
        batch.communicate(timeout=60)
        # Parent gone -> its workers get SIGKILL -> the worker's AUTO gets SIGKILL.
        _, alive = psutil.wait_procs([auto], timeout=DEATH_WAIT_S)
        # The pool's janitor removes the folder then (it gives AUTO 2.5 s to end) and exits.
        _wait_for(lambda: not _leftovers(tmp) and not _processes_naming(tmp), "clean TMPDIR", 5)
    finally:
        _end(batch, tmp)
    assert alive == []


def _long_scenario(folder: Path, *, count: int = 2) -> Path:
    """``count`` native simulate runs of 120 s simulated (about 3 s each; outcomes of several MB,
    more than a socket buffer holds)."""
    return long_scenario(folder, count=count, duration_s=120.0)


def _sending(process) -> bool:
    """Blocked writing to a full socket buffer (its outcome, sent in part)."""
    return "sock_alloc_send" in _wchan(process)


@pytest.mark.slow
def test_ctrl_c_while_an_outcome_is_read_half_way_neither_hangs_nor_loses_it(tmp_path):
    # The interrupt is made to land while the batch is in the middle of reading an outcome: the
    # batch and the workers are stopped and continued so that the batch sits in recv() with part
    # of a worker's outcome read and more of it waiting in the socket when SIGINT arrives.
    if not Path("/proc/self/wchan").exists():
        pytest.skip("needs /proc/PID/wchan (Linux) to see where a process waits")
    tmp, out = tmp_path / "tmp", tmp_path / "out"
    batch = _start(["run", str(_long_scenario(tmp_path)), "--out", str(out), "--jobs", "2"], tmp)
    stopped: list = []
    try:
        workers = _wait_for(lambda: len(w := _workers_of(batch)) == 2 and w, "two workers")
        parent = psutil.Process(batch.pid)
        parent.suspend()  # the workers finish their runs and block sending their outcomes
        stopped.append(parent)
        _wait_for(lambda: all(_sending(w) for w in workers), "worker blocked sending", 60)
        for worker in workers:
            worker.suspend()
            stopped.append(worker)
        parent.resume()  # it reads what is in the sockets and waits in recv() for the rest
        time.sleep(1.0)  # ample for reading the few hundred kB the sockets hold
        parent.suspend()
        for worker in workers:
            worker.resume()  # they fill their sockets again and block
        _wait_for(lambda: all(_sending(w) for w in workers), "worker blocked sending again", 60)
        batch.send_signal(signal.SIGINT)  # pending until the batch goes on: inside recv()
        start = time.monotonic()
        parent.resume()
        stopped.clear()
        _, stderr = batch.communicate(timeout=30)
        elapsed = time.monotonic() - start
    finally:
        for process in stopped:
            with contextlib.suppress(psutil.Error):
                process.resume()
        with contextlib.suppress(subprocess.TimeoutExpired):
            _end(batch, tmp)
    assert batch.returncode == 130, stderr
    assert "combistab: interrupted" in stderr and "Traceback" not in stderr
    assert elapsed < EXIT_BOUND_S
    # Both runs had finished (their outcomes were on the way): both are kept.
    assert sorted(_stored(out).values()) == ["completed", "completed"]
    assert _leftovers(tmp) == []


@pytest.fixture
def dask_cluster(tmp_path):
    pytest.importorskip("distributed")
    cluster = DaskCluster(tmp_path)
    cluster.start_scheduler()
    try:
        yield cluster
    finally:
        cluster.stop()


@pytest.mark.slow
def test_a_late_worker_with_other_code_stops_the_batch_and_says_what_was_kept(dask_cluster, tmp_path):
    dask_cluster.start_worker(name="same")
    out = tmp_path / "out"
    # Ten runs of about 3 s on one single-threaded worker: the other one joins well before the end.
    scenario = _long_scenario(tmp_path, count=10)
    arguments = ["run", str(scenario), "--out", str(out), "--scheduler", dask_cluster.address]
    batch = _start(arguments, tmp_path / "tmp")
    try:
        _wait_for(lambda: _stored(out), "stored run")
        env = os.environ | {"PYTHONPATH": str(_package_copy_with_other_derive(tmp_path / "other"))}
        dask_cluster.start_worker(name="other", env=env, count=2)
        _, stderr = batch.communicate(timeout=120)
    finally:
        _end(batch, tmp_path / "tmp")
    stored = _stored(out)
    assert batch.returncode == 2, stderr
    assert "runs other code than this client: derive/engines/scenarios source digest" in stderr
    assert 0 < len(stored) < 10 and set(stored.values()) == {"completed"}, stored
    count = f"{len(stored)} run{'s' if len(stored) > 1 else ''}"
    assert f"the batch stopped; the {count} already stored came from workers running this code" in stderr
    assert "nothing was stored" not in stderr
