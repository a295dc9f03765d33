"""The arithmetic a tyre law is written in: plain floats, NumPy arrays or SymPy expressions.

A tyre law is written once against the small namespace returned by :func:`math_for`, so the same
definition serves the engines (floats inside per-step callbacks, where ``math`` beats NumPy on a
handful of wheels; arrays for vectorised post-processing) and ``derive/`` (SymPy expressions).
"""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import numpy as np

FLOAT_MATH = SimpleNamespace(name="float", atan=math.atan, sin=math.sin, cos=math.cos, pi=math.pi)
NUMPY_MATH = SimpleNamespace(name="numpy", atan=np.arctan, sin=np.sin, cos=np.cos, pi=np.pi)


def _sympy_math() -> SimpleNamespace:
    import sympy

    return SimpleNamespace(name="sympy", atan=sympy.atan, sin=sympy.sin, cos=sympy.cos, pi=sympy.pi)


def _is_sympy(value: Any) -> bool:
    return type(value).__module__.split(".", 1)[0] == "sympy"


def math_for(*arguments: Any) -> SimpleNamespace:
    """The namespace (``atan``, ``sin``, ``cos``, ``pi``) suited to the given arguments.

    SymPy if any argument is a SymPy object, NumPy if any is an array, plain ``math`` otherwise.
    SymPy is imported only when a SymPy argument is seen.
    """
    if any(_is_sympy(a) for a in arguments):
        return _sympy_math()
    if any(isinstance(a, np.ndarray) for a in arguments):
        return NUMPY_MATH
    return FLOAT_MATH
