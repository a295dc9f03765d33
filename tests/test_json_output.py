"""Output files: strict JSON (no NaN), atomic writes that follow the umask (issue 11, item 16)."""

from __future__ import annotations

import json
import math
import os
import stat

import numpy as np
import pytest
from combistab.scenarios._json_output import json_text, write_text_atomic


def _strict_loads(text: str):
    """json.loads that refuses NaN/Infinity, as JavaScript's JSON.parse and jq do."""

    def refuse(constant: str):
        raise ValueError(f"non-standard JSON constant {constant}")

    return json.loads(text, parse_constant=refuse)


def test_non_finite_numbers_become_null_everywhere_in_a_document():
    document = {
        "threshold_rad": math.nan,
        "bracket": [0.1, np.float64("nan"), math.inf],
        "nested": {"eigenvalue": complex(-0.5, math.inf), "array": np.array([1.0, -np.inf])},
        "count": np.int64(3),
    }
    parsed = _strict_loads(json_text(document))
    assert parsed == {
        "threshold_rad": None,
        "bracket": [0.1, None, None],
        "nested": {"eigenvalue": [-0.5, None], "array": [1.0, None]},
        "count": 3,
    }


@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_atomic_writes_follow_the_umask(tmp_path, umask):
    previous = os.umask(umask)
    try:
        path = tmp_path / "out.json"
        write_text_atomic(path, "{}")
        reference = tmp_path / "plain.json"
        reference.write_text("{}")  # what an ordinary open(..., "w") gives under this umask
    finally:
        os.umask(previous)
    assert stat.S_IMODE(path.stat().st_mode) == stat.S_IMODE(reference.stat().st_mode) == 0o666 & ~umask
    assert path.read_text() == "{}"
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no temporary left
