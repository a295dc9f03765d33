"""The derivation cache when several processes derive the same model at once (batch workers):
a complete folder is never removed under a process that is loading it.

Before the fix, a worker that finished second removed the first one's installed folder before
renaming its own into place, and a worker loading the first one's files in between failed with
FileNotFoundError (seen in a 2-worker batch with a fresh cache).
"""

from __future__ import annotations

import os
import shutil

import combistab.derive._derivation as derivation_module
from combistab.derive import derive, vehicle_parameter_vector
from combistab.scenarios import bundled_vehicle, load_vehicle


def _inode(path) -> int:
    return os.stat(path).st_ino


def test_deriving_again_keeps_the_complete_folder_that_others_may_be_reading(tmp_path):
    vehicle = load_vehicle(bundled_vehicle())
    first = derive(vehicle, order=3, cache_dir=tmp_path)
    inode = _inode(first.directory)
    again = derive(vehicle, order=3, cache_dir=tmp_path, use_cache=False)  # derives, then installs
    assert again.directory == first.directory and _inode(again.directory) == inode
    assert not again.cache_hit
    assert again.truncated.linear(24.0, vehicle_parameter_vector(again, vehicle)).shape == (4, 4)
    # Nothing of the second derivation is left behind.
    assert [p.name for p in tmp_path.iterdir()] == [first.directory.name]


def test_a_folder_another_worker_installed_meanwhile_is_kept(tmp_path, monkeypatch):
    vehicle = load_vehicle(bundled_vehicle())
    installed = {}
    generate = derivation_module._generate

    def generate_while_another_worker_finishes(model, order, route, digest, staging):
        generate(model, order, route, digest, staging)
        # The other worker: the same files, installed at the final name first.
        folder = staging.parent / f"{digest[:20]}-order{order}"
        shutil.copytree(staging, folder)
        installed["inode"] = _inode(folder)

    monkeypatch.setattr(derivation_module, "_generate", generate_while_another_worker_finishes)
    result = derive(vehicle, order=3, cache_dir=tmp_path)
    assert _inode(result.directory) == installed["inode"]
    assert [p.name for p in tmp_path.iterdir()] == [result.directory.name]


def test_an_incomplete_folder_is_replaced(tmp_path):
    vehicle = load_vehicle(bundled_vehicle())
    first = derive(vehicle, order=3, cache_dir=tmp_path)
    (first.directory / "stats.json").unlink()  # as a crash of an older version could leave it
    again = derive(vehicle, order=3, cache_dir=tmp_path)
    assert not again.cache_hit and (again.directory / "stats.json").exists()
    assert [p.name for p in tmp_path.iterdir()] == [first.directory.name]
