"""The generated C model compiled to machine code and called from Python.

:func:`compiled_rhs` builds ``model.so`` from a derivation's ``model.c`` (once: it is kept in the
derivation's cache folder, written atomically so parallel runs never load a half-written
library) and returns ``f(y, V, p) -> ydot`` with the signature of the generated ``full.rhs``.
The call goes through ``ctypes`` with raw buffer addresses, which costs about a microsecond:
ten times less than the generated NumPy code evaluating the same expressions.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ._derivation import Derivation

COMPILE_FLAGS = ("-O2", "-shared", "-fPIC")
"""Flags for ``$CC`` (default ``gcc``): optimised, position-independent shared object."""


class CompilationError(RuntimeError):
    """The C compiler is missing or rejected the generated model."""


def _compiler() -> str:
    compiler = os.environ.get("CC", "gcc")
    if shutil.which(compiler) is None:
        raise CompilationError(
            f"C compiler {compiler!r} not found (set $CC, or install gcc: ./setup.sh installs it)"
        )
    return compiler


def compile_shared_library(sources: list[Path], library: Path, flags: tuple[str, ...] = ()) -> Path:
    """Compile C ``sources`` into the shared object ``library`` with :data:`COMPILE_FLAGS`.

    ``flags`` are added after the sources (include folders, libraries to link). Written to a
    temporary name in the same folder and renamed, so that parallel runs never load a
    half-written library; :class:`CompilationError` with the compiler's message on failure.
    """
    compiler = _compiler()
    descriptor, staging = tempfile.mkstemp(prefix=".model-", suffix=".so", dir=library.parent)
    os.close(descriptor)
    try:
        command = [compiler, *COMPILE_FLAGS, "-o", staging, *(str(s) for s in sources), *flags, "-lm"]
        completed = subprocess.run(command, capture_output=True, text=True)
        if completed.returncode != 0:
            raise CompilationError(f"{' '.join(command)} failed:\n{completed.stderr.strip()}")
        os.replace(staging, library)
    finally:
        if os.path.exists(staging):
            os.remove(staging)
    return library


def cached_shared_library(source: str, folder: Path, stem: str, flags: tuple[str, ...] = ()) -> Path:
    """``folder/<stem>-<hash of source and flags>.so`` compiled from C ``source``, built when absent.

    ``flags`` as for :func:`compile_shared_library`. The source is kept beside it (``.c``, same
    name) for whoever wants to read what runs; both are written under temporary names and
    renamed, so parallel builds never read a half-written file. The library's own SHA-256 is kept
    beside it too (``.so.sha256``): a library that does not match it (damaged on disk: loading a
    truncated one crashed the process with SIGBUS) is built again. :class:`CompilationError` on
    failure.
    """
    folder.mkdir(parents=True, exist_ok=True)
    digest = hashlib.sha256("\0".join([source, *flags]).encode()).hexdigest()[:20]
    name = f"{stem}-{digest}"
    library = folder / f"{name}.so"
    checksum = folder / f"{name}.so.sha256"
    if not (library.exists() and checksum.exists() and checksum.read_text() == _file_sha256(library)):
        descriptor, staging = tempfile.mkstemp(prefix=f".{name}-", suffix=".c", dir=folder)
        with os.fdopen(descriptor, "w") as file:
            file.write(source)
        try:
            compile_shared_library([Path(staging)], library, flags)
        finally:
            os.replace(staging, folder / f"{name}.c")
        descriptor, staging = tempfile.mkstemp(prefix=f".{name}-", suffix=".sha256", dir=folder)
        with os.fdopen(descriptor, "w") as file:
            file.write(_file_sha256(library))
        os.replace(staging, checksum)
    return library


def _file_sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def shared_library(derivation: Derivation) -> Path:
    """Path of the derivation's compiled ``model.so``, building it when absent."""
    library = derivation.directory / "model.so"
    if library.exists():
        return library
    try:
        return compile_shared_library([derivation.directory / "model.c"], library)
    except CompilationError as error:
        raise CompilationError(
            f"{error}; the native engine can use the generated Python instead (rhs='python')"
        ) from None


class CompiledRHS:
    """The full equations ``f(y, V, p) -> ydot`` in machine code (see the module docstring).

    y (n_states,) and p (n_parameters,) as for the generated ``full.rhs``; real inputs only (the
    generated Python serves complex steps). Holds the loaded library.
    """

    def __init__(self, derivation: Derivation):
        self._function = ctypes.CDLL(str(shared_library(derivation))).combistab_rhs
        self._function.argtypes = (ctypes.c_void_p, ctypes.c_double, ctypes.c_void_p, ctypes.c_void_p)
        self._function.restype = None
        self.n_states = len(derivation.states)
        self.n_parameters = len(derivation.parameters)

    @property
    def function(self):
        """The loaded ``combistab_rhs`` (a ctypes function), e.g. for a C integrator to call."""
        return self._function

    def __call__(self, y: np.ndarray, V: float, p: np.ndarray) -> np.ndarray:
        y = self._checked(y, self.n_states, "y")
        p = self._checked(p, self.n_parameters, "p")
        ydot = np.empty(self.n_states)
        self._function(y.ctypes.data, V, p.ctypes.data, ydot.ctypes.data)
        return ydot

    def bound(self, V: float, p: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
        """``f(y) -> ydot`` at fixed V and p, through buffers whose addresses are taken once.

        Taking a NumPy array's address costs about 1 us, more than the model itself; the bound
        function copies y into its own buffer instead. Each call returns a new array.
        """
        state = np.zeros(self.n_states)
        parameters = self._checked(p, self.n_parameters, "p").copy()
        ydot = np.zeros(self.n_states)
        function, speed = self._function, float(V)
        addresses = (state.ctypes.data, parameters.ctypes.data, ydot.ctypes.data)
        state_address, parameters_address, ydot_address = addresses

        def rhs(y: np.ndarray) -> np.ndarray:
            state[:] = y
            function(state_address, speed, parameters_address, ydot_address)
            return ydot.copy()

        rhs.buffers = (state, parameters, ydot)  # keep them alive with the function
        return rhs

    @staticmethod
    def _checked(array, n: int, name: str) -> np.ndarray:
        array = np.ascontiguousarray(array, dtype=np.float64)
        if array.shape != (n,):
            raise ValueError(f"{name} must have shape ({n},), got {array.shape}")
        return array
