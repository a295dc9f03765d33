"""Files and JSON as combistab writes them: strict JSON (null for a missing number), atomic writes
that follow the user's umask.

JSON has no NaN or infinity (``json.dumps`` writes ``NaN``, which strict parsers reject), so
every document is written through :func:`json_text`: a non-finite float becomes ``null``. A
producer that can leave a number undefined says why beside it (e.g. ``threshold_rad: null``
with ``threshold_reason``); this module only guarantees the file is valid JSON.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np


def json_ready(value: Any) -> Any:
    """``value`` with NumPy scalars/arrays as Python values, complex as [re, im], NaN/inf as None."""
    if isinstance(value, dict):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_ready(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_ready(value.tolist())
    if isinstance(value, np.generic):
        return json_ready(value.item())
    if isinstance(value, complex):
        return [json_ready(value.real), json_ready(value.imag)]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Path):
        return str(value)
    return value


def json_text(document: Any, *, indent: int | None = 1) -> str:
    """Strict JSON text of ``document`` (see :func:`json_ready`); never contains NaN."""
    return json.dumps(json_ready(document), indent=indent, allow_nan=False)


def _umask() -> int:
    """The process's umask, read without changing it (Linux reports it in /proc; elsewhere the
    set-and-restore of os.umask, which is not thread-safe, is the only way)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except OSError:
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def write_atomic(path: Path, write: Callable[[Path], None]) -> None:
    """Write ``path`` through ``write(temporary)`` then rename into place (never half a file).

    The file gets the mode an ordinary ``open(path, "w")`` would give it (0666 less the umask),
    not mkstemp's private 0600.
    """
    path = Path(path)
    descriptor, temporary = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    os.close(descriptor)
    try:
        write(Path(temporary))
        os.chmod(temporary, 0o666 & ~_umask())
        os.replace(temporary, path)
    finally:
        if os.path.exists(temporary):
            os.remove(temporary)


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (see :func:`write_atomic`)."""
    write_atomic(path, lambda temporary: temporary.write_text(text))
