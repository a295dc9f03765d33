"""Shared fixtures: a seeded RNG, and writing TOML text to a file under tmp_path."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator, so every random test is reproducible."""
    return np.random.default_rng(20261213)


@pytest.fixture
def write_toml(tmp_path: Path):
    """write_toml(text, name="vehicle.toml") -> Path: dedent ``text`` and write it."""

    def write(text: str, name: str = "vehicle.toml") -> Path:
        path = tmp_path / name
        path.write_text(textwrap.dedent(text))
        return path

    return write
