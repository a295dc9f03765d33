"""The MuJoCo engine plugin ``combistab.tyres`` against the references it replaces and its promises.

References: the tyre plug-in itself (Python floats), the callback engine's Python twin
(``forces="python"``: the same mechanics written as Python arithmetic in ``mjcb_control``, itself
checked against native and the independent model in test_engines_mujoco.py) and ``combistab
simulate`` for the exported model. The plugin computes the same quantities with MuJoCo's own
kinematics (``mj_objectVelocity``, ``mj_applyFT``, a site actuator), so agreements below are
rounding unless a comment says otherwise.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import combistab.engines
import mujoco
import numpy as np
import pytest
from combistab.derive import CompilationError
from combistab.engines import Status, make_engine, tyre_model
from combistab.engines._mujoco import MujocoEngine, _Probe, control_callback
from combistab.engines._mujoco_plugin import (
    STATE_FIELDS,
    lateral_force_function,
    plugin_library,
    tyre_law_source,
)
from combistab.scenarios import bundled_vehicle, load_vehicle
from combistab.scenarios._fig5 import fig5

STEMS = ["tractor_semitrailer", "a_double", "a_triple"]


@pytest.fixture(scope="module")
def vehicle():
    return load_vehicle(bundled_vehicle())


@pytest.fixture(scope="module")
def engine(vehicle):
    return make_engine("mujoco", vehicle)


def articulation_difference(a, b, n_angles: int) -> float:
    return float(np.max(np.abs(a.x[:, :n_angles] - b.x[:, :n_angles])))


def test_the_plugins_law_is_the_plug_ins_at_1000_random_slips_and_loads(engine, rng):
    law = lateral_force_function(engine.plugin_library, "schallamach-turner")
    model = tyre_model("schallamach-turner")
    worst = 0.0
    for _ in range(1000):
        # tan(slip) past saturation both ways; loads, stiffnesses and friction around the
        # bundled vehicles' (Q 5-120 kN, C 0.05-1 MN/rad, mu 0.3-1.2).
        tan_slip = rng.uniform(-3.0, 3.0)
        load, stiffness, mu = rng.uniform(5e3, 1.2e5), rng.uniform(5e4, 1e6), rng.uniform(0.3, 1.2)
        exact = model.lateral_force(tan_slip, load, stiffness, mu)
        worst = max(worst, abs(law(tan_slip, load, stiffness, mu) - exact) / (mu * load))
    # The 1e-12, relative to the force's scale mu Q (|S| < mu Q): the same expression in
    # C and in Python's math (measured 2e-16: one rounding of K or of the sum).
    assert worst < 1e-12


def test_the_plugins_law_source_comes_from_the_plug_in():
    # No second copy of the law: the C is the plug-in's SymPy expression, printed.
    source = tyre_law_source()
    assert "atan((1.0/4.0)*M_PI*C*t/(Q*mu))" in source and '"schallamach-turner"' in source


@pytest.mark.parametrize("stem", ["tractor_semitrailer", "a_double"])
def test_the_plugins_forces_equal_the_callbacks_at_random_states(stem, rng):
    # MuJoCo's accelerations with the plugin, and its tyre and drive-force outputs, against the
    # callback's Python twin at large random states (as test_compiled_tyre_forces_equal_their_
    # python_twin: |phi_i| <= 0.5 rad, |v| <= 1 m/s, |r|, |dphi_i| <= 0.5 rad/s at 10..35 m/s).
    vehicle = load_vehicle(bundled_vehicle(stem))
    plugin, twin = make_engine("mujoco", vehicle), make_engine("mujoco", vehicle, forces="python")
    n, n_tyres = len(vehicle.units), len(plugin.vehicle_tyres())
    first = len(STATE_FIELDS)
    for _ in range(20):
        state = np.concatenate(
            [rng.uniform(-0.5, 0.5, n - 1), rng.uniform(-1.0, 1.0, 1), rng.uniform(-0.5, 0.5, n)]
        )
        speed = rng.uniform(10.0, 35.0)
        data = mujoco.MjData(plugin.model)
        plugin._set_state(data, speed, state)
        data.plugin_state[STATE_FIELDS.index("speed")] = speed
        mujoco.mj_forward(plugin.model, data)
        outputs = data.plugin_state[first : first + 2 * n_tyres]
        drive = data.plugin_state[STATE_FIELDS.index("drive")]
        assert data.plugin_state[STATE_FIELDS.index("trouble")] == 0
        assert data.actuator_force[0] == drive  # the drive actuator carries the plugin's force
        ours = np.concatenate([data.qacc, outputs, [drive]])

        reference_data = mujoco.MjData(twin.model)
        probe = _Probe(n_tyres)
        with control_callback(twin._control(reference_data, probe)):
            twin._set_state(reference_data, speed, state)
            mujoco.mj_forward(twin.model, reference_data)
        assert probe.error is None and probe.trouble is None
        theirs = np.concatenate([reference_data.qacc, probe.tan_slip, probe.tyre_force, [probe.drive_force]])
        # Rounding of the same mechanics by other routes (mj_objectVelocity, mj_applyFT and the
        # drive through a site actuator vs the twin's own virtual work): measured <= 4e-14 of
        # each quantity's scale; the bound of the compiled kernel's test, 1e-12.
        scale = np.maximum(np.abs(theirs), 1.0)
        assert np.max(np.abs(ours - theirs) / scale) < 1e-12


def _runs_agree_with_the_callback(stem: str, speeds) -> list[float]:
    vehicle = load_vehicle(bundled_vehicle(stem))
    plugin, twin = make_engine("mujoco", vehicle), make_engine("mujoco", vehicle, forces="python")
    n_angles = len(vehicle.units) - 1
    initial = np.zeros(len(plugin.state_names))
    initial[0] = 0.01
    differences = []
    for speed in speeds:
        ours = plugin.run(speed, initial, 60.0, outputs=False)
        theirs = twin.run(speed, initial, 60.0, outputs=False)
        assert ours.status is theirs.status is Status.COMPLETED
        differences.append(articulation_difference(ours, theirs, n_angles))
    return differences


def test_a_growing_sway_agrees_with_the_callback_engine_over_60_s():
    # The hardest case of the slow test below: 26 m/s on the tractor-semitrailer, 7 % above V_c,
    # where phi_1 grows from 0.01 to 0.66 rad and amplifies every rounding difference.
    (difference,) = _runs_agree_with_the_callback("tractor_semitrailer", [26.0])
    # The 1e-12 rad; measured 2.0e-13 (the compiled callback kernel differs from the
    # same Python twin by 1.1e-12 here, and from the plugin by 1.3e-12: rounding amplified).
    assert difference < 1e-12


@pytest.mark.slow
@pytest.mark.parametrize("stem", STEMS)
def test_runs_agree_with_the_callback_engine_over_60_s(stem):
    differences = _runs_agree_with_the_callback(stem, [22.0, 24.0, 26.0])
    # The bound at 22, 24 and 26 m/s on every bundled vehicle; measured <= 2e-13 rad.
    assert max(differences) < 1e-12


def test_many_runs_on_threads_are_bit_identical_to_serial_runs(engine):
    # A speed sweep across V_c (24.21 m/s) and a start that diverges within the batch: each
    # case is what its own serial run is, bit for bit, whatever the others do.
    speeds = [22.0, 23.0, 24.0, 25.0, 26.0, 27.0, 12.0]
    starts = [[0.01, 0.0, 0.0, 0.0]] * 6 + [[1.5, 0.0, 0.0, 0.0]]
    many = engine.run_many(speeds, starts, 20.0)
    for speed, start, batched in zip(speeds, starts, many, strict=True):
        alone = engine.run(speed, start, 20.0)
        assert batched.status is alone.status and batched.message == alone.message
        np.testing.assert_array_equal(batched.x, alone.x)
        np.testing.assert_array_equal(batched.tyre_force, alone.tyre_force)
        assert batched.cost == alone.cost
    assert many[-1].status is Status.DIVERGED  # a wheel rolls back at 6.71 s
    assert all(r.status is Status.COMPLETED for r in many[:-1])


def test_onset_and_fig5_thresholds_are_the_callback_engines(vehicle, monkeypatch):
    from combistab.derive import predict
    from combistab.engines import onset_speed, suitable_method

    critical = predict(vehicle, order=3).critical
    method = suitable_method(critical.instability, len(vehicle.units))
    callback = MujocoEngine(vehicle, forces="python")
    ours = onset_speed(make_engine("mujoco", vehicle), critical.speed_mps, method=method)
    theirs = onset_speed(callback, critical.speed_mps, method=method)
    # The same five runs to rounding (1e-14 rad): the onsets agree far inside their own
    # uncertainty (3.8e-5 m/s); measured 8e-14 m/s.
    assert abs(ours.onset_speed_mps - theirs.onset_speed_mps) < 1e-9
    assert len(ours.samples) == len(theirs.samples)

    plugin_result = fig5(vehicle, engines=("mujoco",))
    monkeypatch.setattr(combistab.engines, "make_engine", lambda name, v: MujocoEngine(v, forces="python"))
    callback_result = fig5(vehicle, engines=("mujoco",))
    a, b = plugin_result.engines[0].threshold, callback_result.engines[0].threshold
    # Every bisection run decided alike: the same bracket, to the last bit.
    assert (a.decays_rad, a.grows_rad, len(a.runs)) == (b.decays_rad, b.grows_rad, len(b.runs))
    outcomes = [[c.outcome for c in r.engines[0].cases] for r in (plugin_result, callback_result)]
    assert outcomes[0] == outcomes[1] == ["decays", "decays", "grows"]


def _cli(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "combistab.scenarios", *args],
        capture_output=True,
        text=True,
        env=env or os.environ.copy(),
    )


def test_plain_mujoco_steps_the_exported_model_as_simulate_does(tmp_path):
    file = str(bundled_vehicle())
    disturbance = ["--disturbance", "phi_1=0.02", "--disturbance", "dphi_1=0.01"]
    exported = _cli(
        "export",
        file,
        "--engine",
        "mujoco",
        "--speed",
        "24.5",
        *disturbance,
        "--out",
        str(tmp_path),
        "--json",
    )
    assert exported.returncode == 0, exported.stderr
    paths = json.loads(exported.stdout)
    simulated = _cli(
        "simulate", file, "--engine", "mujoco", "--speed", "24.5", *disturbance, "--duration", "60", "--json"
    )
    assert simulated.returncode == 0, simulated.stderr
    reference = np.array(json.loads(simulated.stdout)["x"])
    # Plain MuJoCo in a process of its own: the library, the model, keyframe 0, mj_step.
    program = textwrap.dedent(
        f"""
        import json, mujoco
        mujoco.mj_loadPluginLibrary({paths["library"]!r})
        model = mujoco.MjModel.from_xml_path({paths["xml"]!r})
        data = mujoco.MjData(model)
        mujoco.mj_resetDataKeyframe(model, data, 0)
        rows = [data.qpos[3:].tolist() + data.qvel.tolist()]
        for _ in range(6000):
            mujoco.mj_step(model, data)
            rows.append(data.qpos[3:].tolist() + data.qvel.tolist())
        print(json.dumps(rows))
        """
    )
    plain = subprocess.run([sys.executable, "-c", program], capture_output=True, text=True)
    assert plain.returncode == 0, plain.stderr
    rows = np.array(json.loads(plain.stdout))
    assert rows.shape == (len(reference), 1 + 4)
    # phi_1 and its rate from qpos, qvel (at psi = 0 the lateral velocity differs by the heading,
    # so compare the articulation): the 1e-9 rad; measured 0 (the same steps).
    assert np.max(np.abs(rows[:, 0] - reference[:, 0])) < 1e-9
    assert np.max(np.abs(rows[:, 4] - reference[:, 3])) < 1e-9
    assert np.max(np.abs(rows[:, 3] - reference[:, 2])) < 1e-9  # the yaw rate r


def test_without_a_c_compiler_the_error_says_so(tmp_path, monkeypatch):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-compiler"))
    with pytest.raises(
        CompilationError, match=r"combistab\.tyres: C compiler .*no-such-compiler.* not found"
    ):
        plugin_library(tmp_path / "cache" / "derive")
    env = os.environ | {
        "CC": str(tmp_path / "no-such-compiler"),
        "COMBISTAB_CACHE": str(tmp_path / "cli-cache"),
    }
    done = _cli("export", str(bundled_vehicle()), "--speed", "24", "--out", str(tmp_path / "out"), env=env)
    # One line that says what is missing and what runs without it, no traceback.
    (line,) = done.stderr.strip().splitlines()
    assert done.returncode == 1 and line.startswith("combistab: building the MuJoCo plugin combistab.tyres: ")
    assert "not found" in line and "forces='python'" in line


def test_a_hand_edited_model_the_plugin_cannot_serve_does_not_load(engine):
    # A wheel with an unknown law, and a drive site turned by 90 degrees (the drive would push
    # sideways while the formula assumes the body's x axis: silently wrong before the check).
    bad_law = engine.mjcf.replace("schallamach-turner", "no-such-law", 1)
    turned = engine.mjcf.replace(
        'name="tractor.drive" pos="0 0 0"', 'name="tractor.drive" pos="0 0 0" euler="0 0 90"'
    )
    assert turned != engine.mjcf
    for text in (bad_law, turned):
        with pytest.raises(ValueError, match="plugin->init failed"):
            mujoco.MjData(mujoco.MjModel.from_xml_string(text))


def test_a_second_copy_of_the_plugin_in_one_process_is_refused_clearly(tmp_path):
    # MuJoCo registers a plugin name once per process: an exported copy loaded first, then the
    # engine's own library, must give a message that says what happened, not MuJoCo's bare one.
    exported = _cli("export", str(bundled_vehicle()), "--speed", "24", "--out", str(tmp_path), "--json")
    assert exported.returncode == 0, exported.stderr
    library = json.loads(exported.stdout)["library"]
    program = (
        f"import mujoco; mujoco.mj_loadPluginLibrary({library!r})\n"
        "from combistab.engines._mujoco_plugin import PluginConflictError, load_plugin\n"
        "try:\n    load_plugin()\nexcept PluginConflictError as error:\n    print(error)\n"
    )
    done = subprocess.run([sys.executable, "-c", program], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "already registered in this process" in done.stdout and "one library per process" in done.stdout


def test_a_run_that_mujoco_stopped_stepping_is_a_divergence_not_a_result(engine, tmp_path, monkeypatch):
    # mujoco.rollout stops at MuJoCo's first warning (here a velocity past 1e10) and repeats the
    # last state for the remaining steps: finite, below 90 degrees, no tyre trouble. Before the
    # fix such a run was "completed" with frozen samples.
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warning to MUJOCO_LOG.TXT in the cwd
    result = engine.run(2e10, [0.01, 0.0, 0.0, 0.0], 1.0, outputs=False)
    assert result.status is Status.DIVERGED
    assert result.message.startswith("diverged at t = 0.0100 s: MuJoCo stopped stepping")
    # Only the samples MuJoCo really stepped to: the start and its first step.
    assert len(result.t) == 2


def test_the_same_plugin_built_under_two_cache_folders_loads_once(tmp_path):
    # Switching COMBISTAB_CACHE within one process builds the same library (same digest) again
    # elsewhere; that is the plugin already registered, not a conflict.
    program = (
        "from pathlib import Path\n"
        "from combistab.engines._mujoco_plugin import load_plugin\n"
        f"first = load_plugin(Path({str(tmp_path / 'a' / 'derive')!r}))\n"
        f"second = load_plugin(Path({str(tmp_path / 'b' / 'derive')!r}))\n"
        "print(first == second, first.name == second.name)\n"
    )
    done = subprocess.run([sys.executable, "-c", program], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["True", "True"]


def test_export_refuses_bad_input_before_any_work(tmp_path):
    # Each names the option, the value and the rule, exit 2, no traceback.
    a_file = tmp_path / "a-file"
    a_file.write_text("")
    file = str(bundled_vehicle())
    cases = [
        (["--speed", "24", "--out", str(a_file)], f"--out {a_file}: is a file, not a folder"),
        (["--speed", "0", "--out", str(tmp_path / "out")], "--speed 0: must be > 0 m/s"),
        (
            ["--speed", "24", "--disturbance", "phi_9=1", "--out", str(tmp_path / "out")],
            "--disturbance phi_9=1: unknown state 'phi_9'; valid states: phi_1, v, r, dphi_1",
        ),
        (
            ["--speed", "24", "--engine", "exudyn", "--out", str(tmp_path / "out")],
            "--engine exudyn: cannot be exported; exportable engines: ['mujoco']",
        ),
    ]
    for arguments, message in cases:
        done = _cli("export", file, *arguments)
        assert done.returncode == 2 and done.stderr.strip() == message, (arguments, done.stderr)
    assert not (tmp_path / "out").exists()


def test_a_damaged_cached_plugin_library_is_built_again(tmp_path):
    # A truncated library in the cache: loading it crashed the process (SIGBUS) before; now the
    # checksum kept beside it fails and the library is compiled again.
    cache = tmp_path / "derive"
    library = plugin_library(cache)
    library.write_bytes(library.read_bytes()[:1000])
    program = (
        "from pathlib import Path\n"
        "from combistab.engines._mujoco_plugin import load_plugin\n"
        f"print(load_plugin(Path({str(cache)!r})).stat().st_size)\n"
    )
    done = subprocess.run([sys.executable, "-c", program], capture_output=True, text=True)
    assert done.returncode == 0, (done.returncode, done.stderr)
    assert int(done.stdout) > 1000
