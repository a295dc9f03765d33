"""Bad input gives a message, not a traceback: exit 2 before any work, naming the argument or the
key and the rule (issue 11, item 11); the CI gate on stable vehicles and its tolerances (items 14,
15); strict JSON on every ``--json`` and output files that follow the umask (item 16).

Most cases call ``main([...])`` in-process (fast); a few run the real ``combistab`` program.
Argument checks are shown to come first by naming a vehicle file that does not exist: the
message is about the argument, not the file.
"""

from __future__ import annotations

import json
import math
import os
import stat
import subprocess
import sys
import types
from pathlib import Path

import pytest
from combistab.scenarios import InputFileError, bundled_vehicle, load_vehicle
from combistab.scenarios._cli import main

VEHICLE = bundled_vehicle()  # the tractor-semitrailer, V_c = 24.2 m/s
NO_FILE = "no-such-vehicle.toml"


def run_combistab(*args: str) -> subprocess.CompletedProcess:
    """The installed console script (beside this Python), as a user runs it."""
    script = Path(sys.executable).with_name("combistab")
    command = [str(script)] if script.exists() else [sys.executable, "-m", "combistab.scenarios"]
    return subprocess.run([*command, *args], capture_output=True, text=True, timeout=120)


def strict_json(text: str):
    """Parse ``text`` as JSON that a strict parser accepts (no NaN, Infinity)."""

    def refuse(constant):
        raise ValueError(f"not JSON: {constant}")

    return json.loads(text, parse_constant=refuse)


# -- simulate: --speed, --duration ---------------------------------------------------------------

DURATION_RULE = "(10 to 360000 samples 0.01 s apart)"
SIMULATE_ARGUMENTS = {
    "duration -1": (["--speed", "20", "--duration", "-1"], f"--duration -1: must be >= 0.1 s {DURATION_RULE}"),
    "duration 0": (["--speed", "20", "--duration", "0"], f"--duration 0: must be >= 0.1 s {DURATION_RULE}"),
    "duration nan": (["--speed", "20", "--duration", "nan"], "--duration nan: must be a finite number (in s)"),
    "duration inf": (["--speed", "20", "--duration", "inf"], "--duration inf: must be a finite number (in s)"),
    # Less than one sample step: Engine.run refused it with a ValueError traceback.
    "duration 0.005": (
        ["--speed", "20", "--duration", "0.005"],
        f"--duration 0.005: must be >= 0.1 s {DURATION_RULE}",
    ),
    # 1e11 samples: MemoryError (745 GiB) before.
    "duration 1e9": (["--speed", "20", "--duration", "1e9"], f"--duration 1e+09: must be <= 3600 s {DURATION_RULE}"),
    "speed 0": (["--speed", "0"], "--speed 0: must be > 0 m/s"),
    "speed -5": (["--speed", "-5"], "--speed -5: must be > 0 m/s"),
    "speed nan": (["--speed", "nan"], "--speed nan: must be a finite number (in m/s)"),
    # Accepted before, and the run "diverged at t = 0".
    "speed inf": (["--speed", "inf"], "--speed inf: must be a finite number (in m/s)"),
    "engine": (["--speed", "20", "--engine", "bullet"], "--engine bullet: Invalid engine 'bullet'. Valid names: "),
}


@pytest.mark.parametrize("case", sorted(SIMULATE_ARGUMENTS))
def test_simulate_arguments_are_checked_before_the_vehicle_is_read(case, capsys):
    arguments, message = SIMULATE_ARGUMENTS[case]
    assert main(["simulate", NO_FILE, *arguments]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err.startswith(message) and err.count("\n") == 1, err


# -- simulate: --disturbance ---------------------------------------------------------------------

DISTURBANCES = {
    "nan": (["phi_1=nan"], "--disturbance phi_1=nan: the value must be a finite number"),
    "inf": (["phi_1=inf"], "--disturbance phi_1=inf: the value must be a finite number"),
    "-inf": (["dphi_1=-inf"], "--disturbance dphi_1=-inf: the value must be a finite number"),
    "no value": (["phi_1"], "--disturbance phi_1: expected STATE=NUMBER, e.g. dphi_1=0.01"),
    "not a number": (["phi_1=abc"], "--disturbance phi_1=abc: expected STATE=NUMBER, e.g. phi_1=0.01"),
    "unknown state": (
        ["psi=0.1"],
        "--disturbance psi=0.1: unknown state 'psi'; valid states: phi_1, v, r, dphi_1",
    ),
    "twice": (["phi_1=0.1", "phi_1=0.2"], "--disturbance phi_1=0.2: state 'phi_1' is given twice"),
}


@pytest.mark.parametrize("case", sorted(DISTURBANCES))
def test_simulate_disturbance_is_checked_before_an_engine_is_built(case, monkeypatch, capsys):
    import combistab.engines

    def no_engine(*args, **kwargs):  # an engine built first would turn this into exit 1
        raise AssertionError("an engine was built before --disturbance was checked")

    monkeypatch.setattr(combistab.engines, "make_engine", no_engine)
    texts, message = DISTURBANCES[case]
    arguments = [item for text in texts for item in ("--disturbance", text)]
    assert main(["simulate", str(VEHICLE), "--speed", "20", *arguments]) == 2
    out, err = capsys.readouterr()
    assert (out, err) == ("", message + "\n")


# -- output paths: simulate --rrd, derive --out --------------------------------------------------


def rrd_cases(tmp_path: Path) -> dict[str, tuple[str, str]]:
    (tmp_path / "folder").mkdir()
    (tmp_path / "a_file").write_text("the user's file\n")
    (tmp_path / "numbers.csv").mkdir()
    return {
        "a folder": (
            str(tmp_path / "folder"),
            f"--rrd {tmp_path / 'folder'}: is a folder; give a file name, e.g. {tmp_path / 'folder' / 'run.rrd'}",
        ),
        "under a file": (
            str(tmp_path / "a_file" / "run.rrd"),
            f"--rrd {tmp_path / 'a_file' / 'run.rrd'}: {tmp_path / 'a_file'} is a file, not a folder",
        ),
        "deep under a file": (
            str(tmp_path / "a_file" / "x" / "run.rrd"),
            f"--rrd {tmp_path / 'a_file' / 'x' / 'run.rrd'}: {tmp_path / 'a_file'} is a file, not a folder",
        ),
        # The numbers go to FILE.csv: the recording would be overwritten by its own CSV.
        "a .csv name": (
            str(tmp_path / "run.csv"),
            f"--rrd {tmp_path / 'run.csv'}: must not end in .csv (that file is written beside it)",
        ),
        "its csv is a folder": (
            str(tmp_path / "numbers.rrd"),
            f"--rrd {tmp_path / 'numbers.rrd'}: {tmp_path / 'numbers.csv'}, written beside it, is a folder",
        ),
    }


@pytest.mark.parametrize("case", ["a folder", "under a file", "deep under a file", "a .csv name", "its csv is a folder"])
def test_simulate_rrd_path_is_checked_before_the_run(case, tmp_path, capsys):
    path, message = rrd_cases(tmp_path)[case]
    assert main(["simulate", NO_FILE, "--speed", "20", "--rrd", path]) == 2
    assert capsys.readouterr() == ("", message + "\n")
    assert (tmp_path / "a_file").read_text() == "the user's file\n"


@pytest.mark.parametrize("under", ["", "x/y"])
def test_derive_out_that_is_a_file_is_refused_before_deriving(under, tmp_path, capsys):
    user_file = tmp_path / "notes.txt"
    user_file.write_text("the user's file\n")
    out = user_file / under if under else user_file
    assert main(["derive", NO_FILE, "--out", str(out)]) == 2
    expected = f"--out {out}: is a file, not a folder" if not under else f"--out {out}: {user_file} is a file, not a folder"
    assert capsys.readouterr() == ("", expected + "\n")
    assert user_file.read_text() == "the user's file\n"


def test_the_reported_cases_exit_2_without_traceback_as_a_program(tmp_path):
    """The real program, for the cases that crashed worst (MemoryError, a run at infinite speed,
    an existing file as derive's folder)."""
    (tmp_path / "a_file").write_text("x\n")
    cases = {
        ("simulate", str(VEHICLE), "--speed", "20", "--duration", "1e9"): "--duration 1e+09: must be <= 3600 s",
        ("simulate", str(VEHICLE), "--speed", "inf", "--duration", "1"): "--speed inf: must be a finite number",
        ("simulate", str(VEHICLE), "--speed", "20", "--rrd", str(tmp_path)): f"--rrd {tmp_path}: is a folder",
        ("derive", str(VEHICLE), "--out", str(tmp_path / "a_file")): f"--out {tmp_path / 'a_file'}: is a file",
    }
    for arguments, message in cases.items():
        run = run_combistab(*arguments)
        assert (run.returncode, run.stdout) == (2, ""), (arguments, run.stderr)
        assert run.stderr.startswith(message) and "Traceback" not in run.stderr, run.stderr


# -- vehicle files -------------------------------------------------------------------------------

BASE = VEHICLE.read_text()
BIG = "1" + "0" * 400  # 1e400: an integer TOML accepts and no float holds (shown as 57 digits...)


def edited(old: str, new: str) -> str:
    assert BASE.count(old) == 1, old
    return BASE.replace(old, new)


VEHICLE_FILES = {
    "integer beyond the float range": (
        edited("mass_kg = 7600.0", f"mass_kg = {BIG}"),
        f"units[0].mass_kg: {BIG[:57]}...: "
        "must be at most 1.8e+308 in magnitude (the float range)",
    ),
    "negative integer beyond the float range": (
        edited("x_m = 1.105,", f"x_m = -{BIG},"),
        f"units[0].axles[0].x_m: -{BIG[:56]}...: "
        "must be at most 1.8e+308 in magnitude (the float range)",
    ),
    "tyres beyond exact integers": (
        edited("tyres = 2 }", f"tyres = 2{BIG[1:]} }}"),
        f"units[0].axles[0].tyres: 2{BIG[1:57]}...: "
        "must be at most 9007199254740992 in magnitude (exact as a float)",
    ),
    # NUL passed validation, then MuJoCo's XML parser failed ("--engine mujoco: XML parse error").
    "NUL in a unit name": (
        edited('name = "tractor"', 'name = "trac\\u0000tor"'),
        "units[0].name: \"trac\\u0000tor\": must not contain control characters ('\\x00'; none allowed)",
    ),
    "escape in the vehicle name": (
        edited('name = "tractor-semitrailer"', 'name = "tractor\\u001b[31m"'),
        "name: \"tractor\\u001B[31m\": must not contain control characters ('\\x1b'; none allowed)",
    ),
    "NUL in the description": (
        edited('description = "optional free text"', 'description = "free\\u0000text"'),
        "description: \"free\\u0000text\": must not contain control characters "
        "('\\x00'; only tab and line breaks allowed)",
    ),
}


@pytest.mark.parametrize("case", sorted(VEHICLE_FILES))
def test_vehicle_file_values_become_problems(case, tmp_path, capsys):
    text, line = VEHICLE_FILES[case]
    path = tmp_path / "vehicle.toml"
    path.write_text(text)
    with pytest.raises(InputFileError) as caught:
        load_vehicle(path)
    assert caught.value.lines() == [f"{path}: {line}"]
    assert main(["validate", str(path)]) == 2
    assert capsys.readouterr().err == f"{path}: {line}\n"


def test_a_description_may_span_lines():
    text = edited('description = "optional free text"', 'description = """two\n\tlines"""')
    assert load_vehicle_text(text).description == "two\n\tlines"


def load_vehicle_text(text: str):
    from combistab.scenarios._table_reader import read_toml_text
    from combistab.scenarios._vehicle_file import vehicle_from_mapping

    return vehicle_from_mapping(read_toml_text(text, source="<test>"), source="<test>")


def test_a_utf8_byte_order_mark_is_accepted(tmp_path, capsys):
    """Editors on Windows write one; it gave "Invalid statement (line 1, col 1)"."""
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + VEHICLE.read_bytes())
    assert load_vehicle(path).units == load_vehicle(VEHICLE).units
    assert main(["validate", str(path)]) == 0
    assert capsys.readouterr().out.startswith(f"{path}: ok: 'tractor-semitrailer', 2 units")


FILES = {
    "Latin-1": ('name = "Anh\xe4nger"\n'.encode("latin-1"), "(document): (not UTF-8): cannot decode the file as UTF-8: invalid continuation byte at byte 11"),
    "UTF-16": (BASE.encode("utf-16"), "(document): (not UTF-8): cannot decode the file as UTF-8: invalid start byte at byte 0"),
    "binary": (bytes(range(256)), "(document): (not UTF-8): cannot decode the file as UTF-8: invalid start byte at byte 128"),
    "not TOML": (b"\x00\x01 binary", "(document): (not TOML): invalid TOML: Invalid statement (at line 1, column 1)"),
    "JSON": (b'{"name": "x"}\n', "(document): (not TOML): invalid TOML: Invalid statement (at line 1, column 1)"),
}


@pytest.mark.parametrize("case", sorted(FILES))
def test_a_file_that_is_not_utf8_toml_gives_one_line_naming_it(case, tmp_path, capsys):
    content, problem = FILES[case]
    path = tmp_path / "vehicle.toml"
    path.write_bytes(content)
    for command in (["validate", str(path)], ["loads", str(path)], ["simulate", str(path), "--speed", "20"]):
        assert main(command) == 2
        assert capsys.readouterr() == ("", f"{path}: {problem}\n")


def test_a_folder_as_the_vehicle_file(tmp_path, capsys):
    assert main(["loads", str(tmp_path)]) == 2
    assert capsys.readouterr().err == f"{tmp_path}: (document): (unreadable): cannot read the file: Is a directory\n"


# -- the CI gate (items 14, 15) ------------------------------------------------------------------


def stable_vehicle(tmp_path: Path) -> Path:
    """The semitrailer's mass centre 2.7 m ahead of its axle: V_c above 65 m/s (Fig. 3 ends
    there), so the vehicle is stable over the whole searched range 1 to 60 m/s."""
    path = tmp_path / "stable.toml"
    path.write_text(edited("cm_x_m = -6.596", "cm_x_m = -5.0"))
    return path


def test_check_passes_a_vehicle_stable_over_the_range(tmp_path, capsys):
    """It said FAIL and exited 3: stability is the good outcome, and AUTO must agree."""
    from combistab.engines._auto import AutoNotInstalledError, find_auto

    path = stable_vehicle(tmp_path)
    assert main(["check", str(path)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[2].split()[:2] == ["predicted", "V_c"]
    assert lines[2].endswith("pass  (stable on [1, 60] m/s: no onset to check)")
    try:
        find_auto()
    except AutoNotInstalledError:
        assert "AUTO Hopf" in lines[3] and "skipped" in lines[3]
    else:
        assert lines[3].endswith("pass  (no Hopf point in [1, 60] m/s either)")
    assert lines[-1] == "all checks passed"


def test_check_on_a_stable_vehicle_asks_every_engine_and_fails_one_that_grows(tmp_path):
    """With --no-auto the gate rested on the prediction alone: a regression that pushed the
    predicted V_c out of the range passed. Now each engine must see a kicked run decay."""
    from combistab.engines._native import NativeEngine
    from combistab.scenarios._check import run_check

    class OtherVehicle(NativeEngine):
        """An engine that disagrees with the prediction: it simulates the default vehicle,
        whose V_c = 24.2 m/s is far below the 60 m/s the check runs at."""

        name = "native-other-vehicle"

        def __init__(self, vehicle, **options):
            super().__init__(load_vehicle(VEHICLE), **options)

    stable = load_vehicle(stable_vehicle(tmp_path))
    predicted, sound, grows = run_check(stable, engines=("native", OtherVehicle), with_auto=False)
    assert predicted.passed and predicted.note == "stable on [1, 60] m/s: no onset to check"
    assert sound.name == "decays native" and sound.passed, sound.note
    assert grows.name == "decays native-other-vehicle" and grows.passed is False
    # At 60 m/s the default vehicle's sway grows until a wheel rolls backwards (measured: t = 28.6 s).
    assert grows.note.startswith("at 60 m/s: diverged: diverged at t = ")


def regressed_native():
    """The native engine with a regression: it simulates 1e-4 below the speed it is asked for,
    so its onset comes out 1e-4 (2.4 mm/s) above V_c."""
    from combistab.engines._native import NativeEngine

    class Regressed(NativeEngine):
        name = "native-regressed"

        def run(self, speed, *args, **kwargs):
            return super().run(speed * (1 - 1e-4), *args, **kwargs)

    return Regressed


def test_check_fails_an_onset_1e_4_off_that_the_former_tolerance_let_through():
    from combistab.scenarios._check import ONSET_RELATIVE_TOLERANCE, run_check

    vehicle = load_vehicle(VEHICLE)
    (sound,) = run_check(vehicle, engines=("native",), with_auto=False)
    (regressed,) = run_check(vehicle, engines=(regressed_native(),), with_auto=False)
    (before,) = run_check(vehicle, engines=(regressed_native(),), with_auto=False, onset_relative_tolerance=1e-3)
    assert sound.passed and not regressed.passed and before.passed
    assert regressed.name == "onset native-regressed"
    # The injected offset is what the gate sees (to the onset's own uncertainty, 1.6e-6 of V_c).
    assert regressed.relative_difference == pytest.approx(1e-4, abs=2e-6)
    # The sound engine's whole error bar (difference + uncertainty) is well inside the tolerance:
    # measured 1.6e-6 of V_c, the tolerance 1e-5.
    assert abs(sound.relative_difference) + sound.uncertainty / sound.reference < ONSET_RELATIVE_TOLERANCE / 3


# -- strict JSON on every --json (item 16) -------------------------------------------------------

NAN = float("nan")


def test_loads_json_is_strict(monkeypatch, capsys):
    from combistab.scenarios import _cli

    monkeypatch.setattr(_cli, "loads_document", lambda vehicle: {"vehicle": vehicle.name, "mu": NAN})
    assert main(["loads", str(VEHICLE), "--json"]) == 0
    assert strict_json(capsys.readouterr().out) == {"vehicle": "tractor-semitrailer", "mu": None}


def test_predict_json_is_strict(monkeypatch, capsys):
    from combistab.derive._predictions import HopfPrediction as Prediction

    document = Prediction.document
    monkeypatch.setattr(Prediction, "document", lambda self: document(self) | {"probe": [NAN, math.inf]})
    assert main(["predict", str(VEHICLE), "--json"]) == 0
    assert strict_json(capsys.readouterr().out)["probe"] == [None, None]


def test_derive_json_is_strict(monkeypatch, tmp_path, capsys, derivation_cache):
    import combistab.derive

    real = combistab.derive.derive

    def derive(vehicle, **options):
        d = real(vehicle, **options, cache_dir=derivation_cache)
        names = ("directory", "stats", "states", "parameters", "cache_hit")
        return types.SimpleNamespace(**{n: getattr(d, n) for n in names}, seconds=NAN)

    monkeypatch.setattr(combistab.derive, "derive", derive)
    assert main(["derive", str(VEHICLE), "--out", str(tmp_path / "out"), "--json"]) == 0
    assert strict_json(capsys.readouterr().out)["seconds"] is None


def test_simulate_json_is_strict(monkeypatch, capsys):
    from combistab.engines import RunResult

    summary = RunResult.summary
    monkeypatch.setattr(RunResult, "summary", lambda self: summary(self) | {"probe": NAN})
    assert main(["simulate", str(VEHICLE), "--speed", "20", "--duration", "0.1", "--json"]) == 0
    document = strict_json(capsys.readouterr().out)
    assert document["probe"] is None and len(document["t"]) == 11


def test_fig5_json_is_strict(monkeypatch, capsys):
    from combistab.scenarios import _fig5

    result = types.SimpleNamespace(document=lambda: {"threshold_rad": NAN}, engines=())
    monkeypatch.setattr(_fig5, "fig5", lambda *a, **k: result)
    assert main(["fig5", str(VEHICLE), "--engines", "native", "--json"]) == 0
    assert strict_json(capsys.readouterr().out) == {"threshold_rad": None}


def test_cycles_json_is_strict(monkeypatch, capsys):
    import combistab.engines
    from combistab.engines._auto import AutoNotInstalledError, find_auto

    try:
        find_auto()
    except AutoNotInstalledError:
        pytest.skip("cycles needs AUTO-07p before it computes anything")
    result = types.SimpleNamespace(document=lambda: {"fold_mps": NAN}, branch=None, exit_status=0)
    monkeypatch.setattr(combistab.engines, "continuation", lambda *a, **k: result)
    assert main(["cycles", str(VEHICLE), "--json"]) == 0
    assert strict_json(capsys.readouterr().out) == {"fold_mps": None}


def test_no_cli_module_writes_json_but_through_json_text():
    """Every command's JSON is printed by json_text (a new command gets this test's attention)."""
    import combistab.scenarios

    folder = Path(combistab.scenarios.__file__).parent
    offenders = [p.name for p in folder.glob("_cli*.py") if "json.dump" in p.read_text()]
    assert offenders == []


# -- output files follow the umask (item 16) -----------------------------------------------------


@pytest.fixture
def umask():
    """set(mask): the process umask for this test (restored after it)."""
    previous = os.umask(0o022)
    os.umask(previous)
    yield os.umask
    os.umask(previous)


@pytest.mark.parametrize("mask", [0o002, 0o077])
def test_derive_files_follow_the_umask(mask, umask, tmp_path, monkeypatch, derivation_cache, capsys):
    """They were copied with the cache's modes (0644, and 0711 for model.so) whatever the umask."""
    monkeypatch.setenv("COMBISTAB_CACHE", str(derivation_cache))
    umask(0o022)  # the cache's files get the modes of the umask they were made under
    assert main(["derive", str(VEHICLE), "--out", str(tmp_path / "warm")]) == 0
    out = tmp_path / "derived"
    umask(mask)
    assert main(["derive", str(VEHICLE), "--out", str(out)]) == 0
    capsys.readouterr()
    modes = {p.name: stat.S_IMODE(p.stat().st_mode) for p in out.iterdir()}
    assert "model.c" in modes
    for name, mode in modes.items():
        # A compiled model keeps its execute bits where the umask allows them.
        expected = (0o777 if name.endswith(".so") else 0o666) & ~mask
        assert mode == expected, (name, oct(mode))
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no temporary left behind


def test_simulate_files_follow_the_umask_and_missing_folders_are_created(umask, tmp_path, capsys):
    umask(0o027)
    rrd = tmp_path / "new" / "folder" / "run.rrd"
    assert main(["simulate", str(VEHICLE), "--speed", "20", "--duration", "0.1", "--rrd", str(rrd)]) == 0
    assert capsys.readouterr().out.splitlines()[-2:] == [f"  wrote {rrd}", f"  wrote {rrd.with_suffix('.csv')}"]
    for path in (rrd, rrd.with_suffix(".csv")):
        assert stat.S_IMODE(path.stat().st_mode) == 0o640, path
