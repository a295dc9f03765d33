"""`pip install .` and `pip install -e .` into fresh virtual environments, used from elsewhere.

Each install goes into a new venv whose only link to this environment is a path entry for the
already-installed dependencies (so nothing is downloaded but the build backend); the checks run
with the working directory outside the source tree.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SUBPACKAGES = ["derive", "engines", "scenarios", "reports"]
GENERIC_NAMES = [*SUBPACKAGES, "tests"]


def _copy_source(destination: Path) -> Path:
    ignore = shutil.ignore_patterns(".git", ".venv*", "build", "*.egg-info", "__pycache__", ".pytest_cache")
    shutil.copytree(REPO, destination, ignore=ignore)
    return destination


def _package_modules(source: Path) -> list[str]:
    """combistab.<folder>[.<sub>...] for every folder with an __init__.py under the subpackages."""
    names = []
    for folder in SUBPACKAGES:
        for init in sorted((source / folder).rglob("__init__.py")):
            parts = init.parent.relative_to(source).parts
            names.append(".".join(("combistab", *parts)))
    return names


def _fresh_venv(path: Path) -> Path:
    subprocess.run([sys.executable, "-m", "venv", str(path)], check=True)
    python = path / "bin" / "python"
    site = subprocess.run(
        [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout.strip()
    # Dependencies come from this environment: a plain path line is appended after the venv's
    # own site-packages, and .pth files in it (such as this checkout's editable finder) are not run.
    Path(site, "zz_dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    return python


def _run(python: Path, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    return subprocess.run([str(python), *args], cwd=cwd, capture_output=True, text=True, env=env)


@pytest.mark.parametrize("editable", [False, True], ids=["pip-install", "pip-install-editable"])
def test_install_into_fresh_venv_and_run_from_elsewhere(editable, tmp_path):
    source = _copy_source(tmp_path / "source")
    python = _fresh_venv(tmp_path / "venv")
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    install = [
        str(python),
        "-m",
        "pip",
        "install",
        "--no-deps",
        "--quiet",
        *(["-e"] if editable else []),
        str(source),
    ]
    done = subprocess.run(install, capture_output=True, text=True, cwd=outside)
    assert done.returncode == 0, done.stderr

    modules = _package_modules(source)
    assert modules[:4] == [f"combistab.{name}" for name in SUBPACKAGES]
    probe = (
        "import importlib, importlib.util, json, sys\n"
        f"modules = {modules!r}\n"
        "files = {m: importlib.import_module(m).__file__ for m in modules}\n"
        f"generic = {{n: importlib.util.find_spec(n) is not None for n in {GENERIC_NAMES!r}}}\n"
        "print(json.dumps({'files': files, 'generic': generic}))\n"
    )
    run = _run(python, "-c", probe, cwd=outside)
    assert run.returncode == 0, run.stderr
    found = json.loads(run.stdout)
    assert found["generic"] == {name: False for name in GENERIC_NAMES}
    venv = (tmp_path / "venv").resolve()
    for module, file in found["files"].items():
        home = source if editable else venv
        assert Path(file).resolve().is_relative_to(home), f"{module} imported from {file}"

    combistab = tmp_path / "venv" / "bin" / "combistab"
    listing = _run(combistab, "vehicles", cwd=outside)
    assert listing.returncode == 0, listing.stderr
    paths = dict(line.split("\t") for line in listing.stdout.splitlines())
    assert Path(paths["tractor_semitrailer"]).resolve().is_relative_to(source if editable else venv)
    validate = _run(combistab, "validate", *paths.values(), cwd=outside)
    assert validate.returncode == 0, validate.stderr
    loads = _run(combistab, "loads", paths["tractor_semitrailer"], "--json", cwd=outside)
    assert loads.returncode == 0, loads.stderr
    assert json.loads(loads.stdout)["vehicle"] == "tractor-semitrailer"

    # The MuJoCo plugin's C template is package data: its source is complete from an install.
    template = _run(
        python,
        "-c",
        "from combistab.engines._mujoco_plugin import plugin_source; s = plugin_source(); "
        "print('law_schallamach_turner' in s and 'mjPLUGIN_LIB_INIT' in s)",
        cwd=outside,
    )
    assert template.returncode == 0 and template.stdout.strip() == "True", template.stderr
