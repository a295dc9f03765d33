"""Batches under faults: shared Dask schedulers, workers that differ or die, interrupts, damaged
run files, and output folders that are not combistab's (issue 11, items 1, 2, 7, 8, 9, 16).

Every fault is real: Dask schedulers and workers are subprocesses on 127.0.0.1 (random free
ports), signals go to real processes, and damaged files are really truncated.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest
from combistab.scenarios import InputFileError, bundled_vehicle
from combistab.scenarios._batch import run_batch
from combistab.scenarios._scenario import load_scenario

VEHICLE = Path(bundled_vehicle())
BIN = Path(sys.executable).parent
COMBISTAB = [sys.executable, "-m", "combistab.scenarios"]


# Without a dashboard, and its HTTP server (which still starts) on a random local port, not on
# 0.0.0.0:8787 where it would collide with other clusters on this machine.
LOCAL_ONLY = ["--no-dashboard", "--dashboard-address", "127.0.0.1:0"]


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _stop(process: subprocess.Popen) -> None:
    """End a process this test started (its whole group: a Dask worker has a nanny child)."""
    if process.poll() is None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGTERM)
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(process.pid, signal.SIGKILL)
            process.wait(timeout=10)
    for stream in (process.stdout, process.stderr):
        if stream is not None:
            stream.close()


class DaskCluster:
    """A `dask scheduler` and `dask worker`s as subprocesses on 127.0.0.1; always cleaned up."""

    def __init__(self, log_dir: Path):
        self.log_dir = log_dir
        self.port = _free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        self.processes: list[subprocess.Popen] = []

    def _start(self, arguments: list[str], name: str, env: dict | None = None) -> subprocess.Popen:
        log = open(self.log_dir / f"{name}.log", "w")  # noqa: SIM115 - closed with the process
        process = subprocess.Popen(
            arguments,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
            env=env,
        )
        log.close()
        self.processes.append(process)
        return process

    def start_scheduler(self) -> None:
        self._start(
            [str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(self.port), *LOCAL_ONLY],
            "scheduler",
        )
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", self.port), 1):
                return
            time.sleep(0.2)
        raise RuntimeError(f"the scheduler did not start: {(self.log_dir / 'scheduler.log').read_text()}")

    def start_worker(
        self, *, name: str = "worker", env: dict | None = None, count: int = 1, wrap: tuple[str, ...] = ()
    ):
        """Start a worker (``wrap``: a command to run it under, e.g. in its own mount namespace)."""
        process = self._start(
            [
                *wrap,
                str(BIN / "dask"),
                "worker",
                self.address,
                "--host",
                "127.0.0.1",
                "--nthreads",
                "1",
                *LOCAL_ONLY,
                "--no-nanny",
                "--name",
                name,
            ],
            name,
            env,
        )
        self.wait_for_workers(count)
        return process

    def wait_for_workers(self, count: int) -> None:
        from distributed import Client

        with Client(self.address, timeout=30) as client:
            client.wait_for_workers(count, timeout=60)

    def stop(self) -> None:
        for process in reversed(self.processes):
            _stop(process)


@pytest.fixture
def dask_cluster(tmp_path):
    pytest.importorskip("distributed")
    cluster = DaskCluster(tmp_path)
    cluster.start_scheduler()
    try:
        yield cluster
    finally:
        cluster.stop()


def _vehicle_copy(folder: Path, *, semitrailer_mass_kg: float) -> Path:
    """The bundled tractor-semitrailer with another semitrailer mass, as its own file."""
    text = VEHICLE.read_text()
    assert "mass_kg = 25400.0" in text
    path = folder / "vehicle.toml"
    folder.mkdir(parents=True, exist_ok=True)
    path.write_text(text.replace("mass_kg = 25400.0", f"mass_kg = {semitrailer_mass_kg!r}"))
    return path


def _predict_scenario(folder: Path, vehicle: Path, *, values=(-6.596, -6.4, -6.2, -6.0)) -> Path:
    path = folder / "scenario.toml"
    path.write_text(
        textwrap.dedent(
            f"""
            name = "shared"
            vehicle = "{vehicle}"
            [vary]
            key = "units[1].cm_x_m"
            values = {list(values)}
            [predict]
            orders = [3]
            """
        )
    )
    return path


def _critical_speeds(out: Path) -> dict[str, float]:
    speeds = {}
    for path in sorted((out / "runs").glob("predict*.json")):
        record = json.loads(path.read_text())
        speeds[record["run_id"]] = record["document"]["predictions"]["order3"]["critical_speed_mps"]
    return speeds


@pytest.mark.slow
def test_two_batches_with_the_same_run_ids_on_one_scheduler_keep_their_own_results(dask_cluster, tmp_path):
    dask_cluster.start_worker()
    light = _predict_scenario(tmp_path / "a", _vehicle_copy(tmp_path / "a", semitrailer_mass_kg=25400.0))
    heavy = _predict_scenario(tmp_path / "b", _vehicle_copy(tmp_path / "b", semitrailer_mass_kg=30000.0))
    outs = {light: tmp_path / "out_a", heavy: tmp_path / "out_b"}
    errors = []

    def run(path: Path) -> None:
        try:
            run_batch(load_scenario(path), outs[path], scheduler=dask_cluster.address, progress=None)
        except Exception as error:  # noqa: BLE001 - re-raised in the test thread below
            errors.append(error)

    # The second batch starts while the first one's tasks are on the scheduler (one worker thread
    # works through them), as two users sharing a cluster would.
    first = threading.Thread(target=run, args=(light,))
    first.start()
    deadline = time.monotonic() + 120
    while not list((outs[light] / "runs").glob("*.json")) and time.monotonic() < deadline:
        time.sleep(0.05)
    run(heavy)
    first.join(timeout=300)
    assert not errors, errors
    # Each batch's own vehicle, run here in this process, is the reference.
    for path in (light, heavy):
        run_batch(load_scenario(path), tmp_path / f"serial_{path.parent.name}", jobs=1, progress=None)
    for path in (light, heavy):
        remote, serial = (
            _critical_speeds(outs[path]),
            _critical_speeds(tmp_path / f"serial_{path.parent.name}"),
        )
        assert remote.keys() == serial.keys() and len(remote) == 4
        # The same computation on the same input in another process: equal to the last bit.
        assert remote == serial, path
    # The vehicles differ enough that a result taken from the other batch could not pass.
    light_vc, heavy_vc = _critical_speeds(outs[light]), _critical_speeds(outs[heavy])
    assert all(abs(light_vc[k] - heavy_vc[k]) > 1e-3 for k in light_vc), (light_vc, heavy_vc)


def _worker_namespace_with(folder: Path, vehicle_text: str) -> tuple[str, ...]:
    """A command prefix giving the worker its own mount namespace, in which ``folder`` is a fresh
    tmpfs holding ``vehicle.toml`` with ``vehicle_text``: another file at the client's path."""
    script = (
        f"mount -t tmpfs tmpfs {folder} && cat > {folder}/vehicle.toml <<'EOF'\n{vehicle_text}\nEOF\n"
        'exec "$@"'
    )
    return ("unshare", "--mount", "--propagation", "private", "sh", "-c", script, "worker-namespace")


@pytest.mark.slow
def test_a_worker_never_reads_the_vehicle_from_its_own_disk(dask_cluster, tmp_path):
    if (
        shutil.which("unshare") is None
        or subprocess.run(["unshare", "--mount", "true"], capture_output=True).returncode
    ):
        pytest.skip("needs unshare --mount (a private mount namespace for the worker)")
    client_side = tmp_path / "inputs"
    vehicle = _vehicle_copy(client_side, semitrailer_mass_kg=25400.0)
    scenario = _predict_scenario(tmp_path, vehicle, values=(-6.596, -6.2))
    # The worker sees another file at the client's path: the 30 t semitrailer.
    other = VEHICLE.read_text().replace("mass_kg = 25400.0", "mass_kg = 30000.0")
    dask_cluster.start_worker(wrap=_worker_namespace_with(client_side, other))
    run_batch(load_scenario(scenario), tmp_path / "remote", scheduler=dask_cluster.address, progress=None)
    run_batch(load_scenario(scenario), tmp_path / "serial", jobs=1, progress=None)
    remote, serial = _critical_speeds(tmp_path / "remote"), _critical_speeds(tmp_path / "serial")
    # The client's vehicle, computed elsewhere: equal to the last bit.
    assert remote == serial and len(remote) == 2


def _package_copy_with_other_derive(folder: Path) -> Path:
    """combistab's sources copied under ``folder/combistab``, with one derive/ file changed (as a
    worker with another version of the code would have); returns the PYTHONPATH entry."""
    package = Path(__import__("combistab.derive").derive.__file__).resolve().parent.parent
    for name in ("derive", "engines", "scenarios", "reports"):
        shutil.copytree(
            package / name, folder / "combistab" / name, ignore=shutil.ignore_patterns("__pycache__")
        )
    series = folder / "combistab" / "derive" / "_series.py"
    series.write_text(series.read_text() + "\n# a change on the worker only\n")
    return folder


@pytest.mark.slow
def test_a_worker_running_other_code_is_refused(dask_cluster, tmp_path):
    from combistab.scenarios._scenario import code_digest

    env = os.environ | {"PYTHONPATH": str(_package_copy_with_other_derive(tmp_path / "other"))}
    dask_cluster.start_worker(env=env)
    scenario = _predict_scenario(tmp_path, VEHICLE, values=(-6.596,))
    out = tmp_path / "out"
    run = subprocess.run(
        [*COMBISTAB, "run", str(scenario), "--out", str(out), "--scheduler", dask_cluster.address],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 2, run.stderr
    assert "runs other code than this client: derive/engines/scenarios source digest" in run.stderr
    # Both digests are named: the worker's (another one) and this client's.
    assert f"on the worker, {code_digest()} on this client" in run.stderr
    assert "Traceback" not in run.stderr
    assert not out.exists()  # refused before the folder was made: nothing stored


def _is_key_of(key: str, run_id: str) -> bool:
    """Whether a task key is that of ``run_id`` (``combistab-<run_id>[-<token>]``)."""
    return key == f"combistab-{run_id}" or key.startswith(f"combistab-{run_id}-")


@pytest.mark.slow
def test_the_client_releases_each_result_once_it_is_stored(dask_cluster, tmp_path, monkeypatch):
    from combistab.scenarios import _batch
    from distributed import Client

    dask_cluster.start_worker()
    scenario = _predict_scenario(tmp_path, VEHICLE, values=(-6.596, -6.5, -6.4, -6.3, -6.2))
    write = _batch.write_outcome
    stored: list[str] = []
    held_after_store: list[list[str]] = []

    with Client(dask_cluster.address, timeout=30, set_as_default=False) as observer:

        def write_and_look(runs_dir, spec, outcome):
            record = write(runs_dir, spec, outcome)
            # The earlier runs are on disk: the scheduler must have forgotten them (a worker lost
            # now would otherwise make it compute them again). Releasing is a message, so poll.
            deadline = time.monotonic() + 10
            while True:
                keys = observer.run_on_scheduler(lambda dask_scheduler: list(dask_scheduler.tasks))
                held = [r for r in stored if any(_is_key_of(k, r) for k in keys)]
                if not held or time.monotonic() > deadline:
                    break
                time.sleep(0.1)
            held_after_store.append(held)
            stored.append(spec.run_id)
            return record

        monkeypatch.setattr(_batch, "write_outcome", write_and_look)
        summary = run_batch(
            load_scenario(scenario), tmp_path / "out", scheduler=dask_cluster.address, progress=None
        )
    assert summary.statuses == {"completed": 5}
    assert held_after_store == [[]] * 5


@pytest.mark.slow
def test_a_scheduler_without_workers_is_reported_after_the_wait(dask_cluster, tmp_path):
    scenario = _predict_scenario(tmp_path, VEHICLE, values=(-6.596,))
    out = tmp_path / "out"
    start = time.monotonic()
    run = subprocess.run(
        [
            *COMBISTAB,
            "run",
            str(scenario),
            "--out",
            str(out),
            "--scheduler",
            dask_cluster.address,
            "--worker-wait",
            "2",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    elapsed = time.monotonic() - start
    assert run.returncode == 2, run.stderr
    assert f"--scheduler {dask_cluster.address}: the scheduler has no workers (waited 2 s" in run.stderr
    # 2 s of waiting plus the interpreter's start (about 2 s here) and the connection.
    assert elapsed < 30
    assert not out.exists()  # nothing stored, not even as failed


@pytest.mark.slow
def test_an_unreachable_scheduler_is_reported_within_the_connect_timeout(tmp_path):
    from combistab.scenarios._dask_backend import CONNECT_TIMEOUT_S

    scenario = _predict_scenario(tmp_path, VEHICLE, values=(-6.596,))
    address = f"tcp://127.0.0.1:{_free_port()}"  # nothing listens there
    start = time.monotonic()
    run = subprocess.run(
        [*COMBISTAB, "run", str(scenario), "--out", str(tmp_path / "out"), "--scheduler", address],
        capture_output=True,
        text=True,
        timeout=120,
    )
    elapsed = time.monotonic() - start
    assert run.returncode == 2 and "Traceback" not in run.stderr, run.stderr
    assert f"--scheduler {address}: no Dask scheduler answered within {CONNECT_TIMEOUT_S:g} s" in run.stderr
    # The timeout plus the interpreter's start; far below the 30 s of distributed's own default.
    assert elapsed < CONNECT_TIMEOUT_S + 10
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["--jobs", "-1"], "argument --jobs: -1: must be >= 1"),
        (["--jobs", "0"], "argument --jobs: 0: must be >= 1"),
        (["--jobs", "two"], "argument --jobs: 'two': must be a whole number >= 1"),
        (["--worker-wait", "nan"], "argument --worker-wait: nan: must be a finite number of seconds > 0"),
        (
            ["--scheduler", "garbage"],
            "--scheduler 'garbage': not a Dask scheduler address; give tcp://HOST:PORT",
        ),
        (["--scheduler", "http://127.0.0.1:8787/status"], "(that is a web address, e.g. the dashboard's;"),
        (["--scheduler", "tcp://127.0.0.1:70000"], "port 70000 is not in 1..65535"),
    ],
)
def test_bad_run_arguments_exit_2_before_anything_is_created(tmp_path, arguments, message):
    scenario = _predict_scenario(tmp_path, VEHICLE, values=(-6.596,))
    out = tmp_path / "out"
    run = subprocess.run(
        [*COMBISTAB, "run", str(scenario), "--out", str(out), *arguments], capture_output=True, text=True
    )
    assert run.returncode == 2, run.stderr
    assert message in run.stderr
    assert "Traceback" not in run.stderr
    assert not out.exists()


@pytest.mark.parametrize(
    ("name", "rule"),
    [
        ("../escaped", "must be a plain file name: no path separators"),
        ("..", 'must be a plain file name: not ".", and no ".."'),
        ("runs\\\\x", "must be a plain file name: no path separators"),
        # (control characters are refused in every string of a file, before the name's own rule)
        ("a\\u0000b", "control characters"),
        ("x" * 300, "must be at most 100 characters (it names files), not 300"),
    ],
)
def test_a_scenario_name_must_be_a_plain_file_name(write_toml, name, rule):
    path = write_toml(f'name = "{name}"\nvehicle = "{VEHICLE}"\n[predict]\norders = [3]\n', name="s.toml")
    with pytest.raises(InputFileError, match=r"s\.toml: name: .*: .*" + re.escape(rule)):
        load_scenario(path)


def test_an_escaping_name_writes_nothing_outside_out(write_toml, tmp_path):
    path = write_toml(f'name = "../escaped"\nvehicle = "{VEHICLE}"\n[predict]\norders = [3]\n', name="s.toml")
    out = tmp_path / "deep" / "out"
    run = subprocess.run([*COMBISTAB, "run", str(path), "--out", str(out)], capture_output=True, text=True)
    assert run.returncode == 2, run.stderr
    assert 'name: "../escaped": must be a plain file name' in run.stderr
    assert not (tmp_path / "deep").exists()


def _small_scenario(folder: Path, *, name: str = "small", speeds=(22.0, 24.0)) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.toml"
    path.write_text(
        textwrap.dedent(
            f"""
            name = "{name}"
            vehicle = "{VEHICLE}"
            [predict]
            orders = [3]
            [simulate]
            engines = ["native"]
            speeds_mps = {list(speeds)}
            duration_s = 20.0
            """
        )
    )
    return path


def test_a_folder_of_the_users_files_is_refused_and_left_alone(tmp_path):
    mine = tmp_path / "project"
    mine.mkdir()
    files = {
        "vehicle.toml": "# my vehicle\n",
        "scenario.toml": "# my scenario\n",
        "report.md": "# my notes\n",
    }
    for name, text in files.items():
        (mine / name).write_text(text)
    other = _small_scenario(tmp_path / "elsewhere", name="other")
    run = subprocess.run(
        [*COMBISTAB, "run", str(other), "--out", "."], capture_output=True, text=True, cwd=mine
    )
    assert run.returncode == 2, run.stderr
    assert "--out .: not empty and not a combistab batch folder (no .combistab-batch)" in run.stderr
    assert {p.name: p.read_text() for p in mine.iterdir()} == files


def test_out_equal_to_the_scenarios_own_folder_is_refused_not_a_traceback(tmp_path):
    mine = tmp_path / "project"
    mine.mkdir()
    shutil.copyfile(VEHICLE, mine / "vehicle.toml")
    (mine / "scenario.toml").write_text('vehicle = "vehicle.toml"\n[predict]\norders = [3]\n')
    before = {p.name: p.read_bytes() for p in mine.iterdir()}
    run = subprocess.run(
        [*COMBISTAB, "run", "scenario.toml", "--out", "."], capture_output=True, text=True, cwd=mine
    )
    # Was: a SameFileError traceback (exit 1).
    assert run.returncode == 2 and "Traceback" not in run.stderr, run.stderr
    assert "--out .: not empty and not a combistab batch folder" in run.stderr
    assert {p.name: p.read_bytes() for p in mine.iterdir()} == before


def test_out_may_be_the_batch_folder_holding_the_scenario_copy(tmp_path):
    scenario = _small_scenario(tmp_path / "inputs")
    out = tmp_path / "out"
    first = subprocess.run(
        [*COMBISTAB, "run", str(scenario), "--out", str(out), "--jobs", "1"], capture_output=True, text=True
    )
    assert first.returncode == 0, first.stderr
    # The batch again, from the copy it keeps of its scenario: its own folder as --out.
    again = subprocess.run(
        [*COMBISTAB, "run", "scenario.toml", "--out", ".", "--jobs", "1"],
        capture_output=True,
        text=True,
        cwd=out,
    )
    assert again.returncode == 0, again.stderr
    assert "3 of 3 runs already done" in again.stderr


def _strict_json(path: Path):
    def refuse(constant):
        raise ValueError(f"{path.name}: {constant} is not JSON")

    return json.loads(path.read_text(), parse_constant=refuse)


def test_batch_files_are_strict_json_and_follow_the_umask(write_toml, tmp_path, monkeypatch):
    from combistab.scenarios import _run_execution

    def undefined(spec, vehicle):  # a result with a number that is not defined
        return "completed", {"threshold_rad": float("nan"), "bound": float("inf")}, {}

    monkeypatch.setitem(_run_execution.EXECUTORS, "predict", undefined)
    path = write_toml(f'vehicle = "{VEHICLE}"\n[predict]\norders = [3]\n', name="s.toml")
    out = tmp_path / "out"
    previous = os.umask(0o022)
    try:
        run_batch(load_scenario(path), out, jobs=1, progress=None)
    finally:
        os.umask(previous)
    record = _strict_json(out / "runs" / "predict.json")
    assert record["document"] == {"threshold_rad": None, "bound": None}
    _strict_json(out / "batch.json")
    for written in [
        out / "batch.json",
        out / "runs" / "predict.json",
        out / "scenario.toml",
        out / "vehicle.toml",
    ]:
        assert written.stat().st_mode & 0o777 == 0o644, written


@pytest.fixture
def stored_batch(tmp_path, monkeypatch):
    """A finished small batch (predict + two simulate runs, each with arrays) and its scenario.

    The code digest is pinned: these tests are about the stored files, not about code changes
    (which rerun everything, see test_scenarios_batch.py::test_a_code_change_reruns_the_batch).
    """
    from combistab.scenarios import _scenario

    monkeypatch.setattr(_scenario, "code_digest", lambda: "pinned")
    scenario = _small_scenario(tmp_path / "inputs")
    out = tmp_path / "out"
    run_batch(load_scenario(scenario), out, jobs=1, progress=None)
    return scenario, out


def _damage_truncated_npz(runs: Path) -> str:
    npz = runs / "simulate__native__V=22__d0.npz"
    npz.write_bytes(npz.read_bytes()[: npz.stat().st_size // 2])
    return "simulate__native__V=22__d0"


def _damage_list_json(runs: Path) -> str:
    (runs / "simulate__native__V=24__d0.json").write_text("[]")
    return "simulate__native__V=24__d0"


def _damage_empty_document(runs: Path) -> str:
    path = runs / "predict.json"
    record = json.loads(path.read_text())
    record["document"] = {}  # the right digest, an empty document
    path.write_text(json.dumps(record))
    return "predict"


def _damage_truncated_json(runs: Path) -> str:
    path = runs / "predict.json"
    path.write_text(path.read_text()[:100])
    return "predict"


DAMAGES = {
    "truncated npz": _damage_truncated_npz,
    "json []": _damage_list_json,
    "right digest, empty document": _damage_empty_document,
    "truncated json": _damage_truncated_json,
}


@pytest.mark.parametrize("damage", DAMAGES)
def test_a_damaged_stored_run_is_redone_with_a_warning(stored_batch, capsys, damage):
    from combistab.reports import build_report

    scenario, out = stored_batch
    before = {p.name: p.read_bytes() for p in (out / "runs").iterdir()}
    run_id = DAMAGES[damage](out / "runs")
    capsys.readouterr()
    # `combistab report` on the damaged folder: a message naming the run, exit 2, no traceback.
    report = subprocess.run(
        [*COMBISTAB, "report", str(out), "--no-recording"], capture_output=True, text=True
    )
    assert report.returncode == 2, report.stderr
    assert run_id in report.stderr and "damaged or missing; run the batch again" in report.stderr
    summary = run_batch(load_scenario(scenario), out, jobs=1, progress=None)
    assert summary.damaged == (run_id,) and summary.skipped == 2
    assert summary.statuses == {"completed": 3}
    warning = capsys.readouterr().err
    assert "combistab: warning: " in warning and f"; running {run_id} again" in warning
    # Redone, it is the same result as before (wall times aside).
    redone = json.loads((out / "runs" / f"{run_id}.json").read_text())["document"]
    original = json.loads(before[f"{run_id}.json"])["document"]
    redone.pop("wall_seconds", None), original.pop("wall_seconds", None)
    assert redone == original
    if f"{run_id}.npz" in before:
        assert (out / "runs" / f"{run_id}.npz").read_bytes() == before[f"{run_id}.npz"]
    assert build_report(out, recording=False)


def _read_only_runner() -> list[str] | None:
    """A command prefix that runs without root's power to write anywhere (CAP_DAC_OVERRIDE), or
    None when not root (mode bits apply already) ... and [] then."""
    if os.geteuid() != 0:
        return []
    if shutil.which("setpriv") is None:
        return None
    return ["setpriv", "--bounding-set", "-dac_override,-dac_read_search", "--inh-caps", "-all"]


@pytest.mark.parametrize("read_only", ["out", "out/runs"])
def test_a_read_only_output_folder_is_found_before_any_work(stored_batch, tmp_path, read_only):
    prefix = _read_only_runner()
    if prefix is None:
        pytest.skip("root without setpriv: cannot drop the power to write into read-only folders")
    scenario, out = stored_batch
    (out / "runs" / "predict.json").unlink()  # one run to do
    folder = tmp_path / read_only
    folder.chmod(0o555)
    try:
        start = time.monotonic()
        run = subprocess.run(
            [*prefix, *COMBISTAB, "run", str(scenario), "--out", str(out), "--jobs", "1"],
            capture_output=True,
            text=True,
        )
        elapsed = time.monotonic() - start
    finally:
        folder.chmod(0o755)
    assert run.returncode == 2, run.stderr
    assert f"--out {folder}: cannot write there (Permission denied); nothing was run" in run.stderr
    assert not (out / "runs" / "predict.json").exists()
    # The interpreter's start (2 s here) and no run: the prediction alone takes longer cold.
    assert elapsed < 15


def _long_scenario(folder: Path, *, count: int, duration_s: float = 600.0) -> Path:
    """``count`` native simulate runs of about 4 s each (600 s simulated; measured 3.7-4.3 s on
    this 2-core machine), no report: long enough to be interrupted in the middle of one."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "long.toml"
    speeds = [20.0 + 0.5 * k for k in range(count)]
    path.write_text(
        textwrap.dedent(
            f"""
            name = "long"
            vehicle = "{VEHICLE}"
            [simulate]
            engines = ["native"]
            speeds_mps = {speeds}
            duration_s = {duration_s}
            [outputs]
            recording = false
            report = false
            """
        )
    )
    return path


def _start_batch(scenario: Path, out: Path, *arguments: str) -> subprocess.Popen:
    return subprocess.Popen(
        [*COMBISTAB, "run", str(scenario), "--out", str(out), *arguments],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # so that a leftover worker can be found and ended by the test
    )


def _workers_of(process: subprocess.Popen, count: int, timeout_s: float = 60) -> list:
    """The batch's worker processes (spawned interpreters), once ``count`` of them are running."""
    import psutil

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        workers = [
            child
            for child in psutil.Process(process.pid).children()
            if "spawn_main" in " ".join(child.cmdline())
        ]
        if len(workers) >= count:
            return workers
        time.sleep(0.1)
    raise AssertionError(f"no {count} workers after {timeout_s} s")


def _stored(out: Path) -> dict[str, str]:
    return (
        {p.stem: json.loads(p.read_text())["status"] for p in (out / "runs").glob("*.json")}
        if (out / "runs").exists()
        else {}
    )


def _wait_for_stored(out: Path, count: int, timeout_s: float = 120) -> None:
    deadline = time.monotonic() + timeout_s
    while len(_stored(out)) < count:
        assert time.monotonic() < deadline, f"fewer than {count} runs stored after {timeout_s} s"
        time.sleep(0.05)


@pytest.mark.slow
def test_a_killed_worker_fails_only_the_run_it_was_running(tmp_path):
    scenario = _long_scenario(tmp_path, count=5)
    out = tmp_path / "out"
    batch = _start_batch(scenario, out, "--jobs", "2")
    try:
        victim = _workers_of(batch, 2)[0]
        _wait_for_stored(out, 1)  # the workers are busy with runs now
        victim.kill()
        _, stderr = batch.communicate(timeout=300)
    finally:
        _stop(batch)
    # One run failed (its worker died); the four others completed.
    statuses = _stored(out)
    assert sorted(statuses.values()) == ["completed"] * 4 + ["failed"], (statuses, stderr)
    (failed,) = [r for r, s in statuses.items() if s == "failed"]
    error = json.loads((out / "runs" / f"{failed}.json").read_text())["document"]["error"]
    assert error == "the worker process running it died (killed by SIGKILL)"
    assert batch.returncode == 1  # failed runs: retried by the next run
    again = subprocess.run(
        [*COMBISTAB, "run", str(scenario), "--out", str(out)], capture_output=True, text=True
    )
    assert again.returncode == 0 and "4 of 5 runs already done" in again.stderr, again.stderr
    assert sorted(_stored(out).values()) == ["completed"] * 5


@pytest.mark.slow
@pytest.mark.parametrize("parent_signal", [signal.SIGKILL, signal.SIGTERM])
def test_workers_die_with_the_batch(tmp_path, parent_signal):
    import psutil

    scenario = _long_scenario(tmp_path, count=4)
    batch = _start_batch(scenario, tmp_path / "out", "--jobs", "2")
    try:
        workers = _workers_of(batch, 2)
        os.kill(batch.pid, parent_signal)
        batch.wait(timeout=30)
        # The kernel ends them as the parent dies (PR_SET_PDEATHSIG): well within 5 s.
        gone, alive = psutil.wait_procs(workers, timeout=5)
        assert not alive, alive
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(batch.pid, signal.SIGKILL)  # leftovers, were the test to fail
        _stop(batch)  # reaps it and closes its pipes


@pytest.mark.slow
@pytest.mark.parametrize("jobs", ["1", "2"])
def test_ctrl_c_keeps_what_finished_and_exits_130_at_once(tmp_path, jobs):
    scenario = _long_scenario(tmp_path, count=5)
    out = tmp_path / "out"
    batch = _start_batch(scenario, out, "--jobs", jobs)
    try:
        _wait_for_stored(out, 1)
        time.sleep(1.0)  # into the middle of the next run(s)
        finished = _stored(out)
        start = time.monotonic()
        batch.send_signal(signal.SIGINT)
        _, stderr = batch.communicate(timeout=60)
        elapsed = time.monotonic() - start
    finally:
        _stop(batch)
    assert batch.returncode == 130, stderr
    assert "combistab: interrupted" in stderr and "Traceback" not in stderr
    assert elapsed < 2.0  # the bound (was 21 s with the process pool)
    stored = _stored(out)
    # What finished before the interrupt is kept; nothing is stored as failed; at most the runs
    # that finished in the last second are there besides (never the interrupted one, half run).
    assert finished.items() <= stored.items() and set(stored.values()) == {"completed"}
    assert len(stored) < 5
    report = subprocess.run([*COMBISTAB, "report", str(out)], capture_output=True, text=True)
    assert report.returncode == 2 and "the batch did not finish (no batch.json)" in report.stderr
    again = subprocess.run(
        [*COMBISTAB, "run", str(scenario), "--out", str(out), "--jobs", jobs], capture_output=True, text=True
    )
    assert again.returncode == 0, again.stderr
    assert f"{len(stored)} of 5 runs already done" in again.stderr
    assert sorted(_stored(out).values()) == ["completed"] * 5


@pytest.mark.slow
def test_ctrl_c_on_a_dask_batch_keeps_what_finished_and_exits_130(dask_cluster, tmp_path):
    dask_cluster.start_worker()
    scenario = _long_scenario(tmp_path, count=4)
    out = tmp_path / "out"
    batch = _start_batch(scenario, out, "--scheduler", dask_cluster.address)
    try:
        _wait_for_stored(out, 1)
        finished = _stored(out)
        start = time.monotonic()
        batch.send_signal(signal.SIGINT)
        _, stderr = batch.communicate(timeout=60)
        elapsed = time.monotonic() - start
    finally:
        _stop(batch)
    assert batch.returncode == 130 and "combistab: interrupted" in stderr, stderr
    assert elapsed < 2.0  # as for local workers (measured 0.2 s)
    stored = _stored(out)
    assert finished.items() <= stored.items() and set(stored.values()) == {"completed"}
    assert len(stored) < 4


def test_a_task_on_a_worker_with_other_code_refuses_to_run(tmp_path):
    # The check inside each task, for workers that join after the one before submitting.
    from combistab.scenarios._dask_backend import WorkerMismatchError, checked_run
    from combistab.scenarios._scenario import code_digest

    (spec,) = load_scenario(_predict_scenario(tmp_path, VEHICLE, values=(-6.596,))).runs()
    payload = spec.__dict__ | {"code_digest": "0123456789abcdef"}
    with pytest.raises(
        WorkerMismatchError,
        match=f"derive/engines/scenarios source digest {code_digest()} on the worker, 0123456789abcdef on this client",
    ):
        checked_run(payload)


def test_a_shipped_vehicle_that_does_not_match_its_digest_is_not_run(tmp_path):
    from combistab.scenarios._run_execution import execute_run

    (spec,) = load_scenario(_predict_scenario(tmp_path, VEHICLE, values=(-6.596,))).runs()
    payload = spec.__dict__ | {"vehicle_text": spec.vehicle_text.replace("25400.0", "30000.0")}
    outcome = execute_run(payload)
    assert outcome.status == "failed"
    assert outcome.document["error"].startswith(
        f"ShippedInputError: {VEHICLE}: the shipped vehicle text has digest "
    )
    assert outcome.document["error"].endswith(f", the client's file {spec.vehicle_digest}")


def test_report_refuses_a_folder_whose_resume_was_interrupted(stored_batch, tmp_path):
    """An interrupted resume after an input change left the old index beside runs of the new
    inputs, and `report` rendered the mixture with exit 0. A starting batch removes the index."""
    from combistab.scenarios._run_store import prepare_folder

    scenario, out = stored_batch
    loaded = load_scenario(scenario)
    assert (out / "batch.json").exists() and (out / "verdicts.json").exists()
    # What `combistab run` does first, before its first run (here: interrupted right after).
    prepare_folder(out, scenario_source=loaded.source, vehicle_path=loaded.vehicle_path, name=loaded.name)
    report = subprocess.run([*COMBISTAB, "report", str(out), "--no-recording"], capture_output=True, text=True)
    assert report.returncode == 2
    assert "the batch did not finish (no batch.json)" in report.stderr
    # Nor do the previous batch's verdicts stay beside the new runs (a CI display reads them).
    assert not (out / "verdicts.json").exists()


def test_report_refuses_a_run_that_is_not_the_one_its_index_lists(stored_batch):
    """An intact record of other inputs (its own checksum right) under a finished index."""
    from combistab.scenarios._run_store import _checksum

    _, out = stored_batch
    path = out / "runs" / "predict.json"
    record = json.loads(path.read_text())
    record["digest"] = "0" * 16  # the run of another vehicle text, say
    record["checksum"] = _checksum(record)
    path.write_text(json.dumps(record))
    report = subprocess.run([*COMBISTAB, "report", str(out), "--no-recording"], capture_output=True, text=True)
    assert report.returncode == 2
    assert "predict.json: not the run the index lists (digest 0000000000000000" in report.stderr


def test_task_keys_differ_with_the_run_content_alone():
    """Two batches writing to the same folder with equal run ids but another vehicle text must
    not share a task key (the folder alone would not tell them apart)."""
    from combistab.scenarios._dask_backend import task_key

    spec = {"run_id": "predict", "study": "predict", "vehicle_text": "name = 'a'", "parameters": {}}
    other = spec | {"vehicle_text": "name = 'b'"}
    assert task_key(spec, "/out") != task_key(other, "/out")
    assert task_key(spec, "/out") == task_key(dict(spec), "/out")  # deterministic, by content
    assert task_key(spec, "/out").startswith("combistab-predict-")
