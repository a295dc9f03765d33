"""The MuJoCo engine plugin ``combistab.tyres``: its C source, built once, loaded into MuJoCo.

The plugin (``_mujoco_tyre_plugin.c``, whose header says what it computes) applies the tyre
plug-in's lateral forces at MuJoCo's passive stage and the exact constant-forward-speed drive force
at its actuator stage, and removes each step's speed drift after the step: no Python in the step
loop, so ``mujoco.rollout`` runs it on all cores and a plain MuJoCo program steps an exported
model (:func:`plugin_mjcf_elements`) on its own.

The laws are not written twice: :func:`tyre_law_source` prints each registered tyre model's
``lateral_force`` on SymPy symbols (t, Q, C, mu) as C (``sympy.ccode``, common subexpressions
shared), so the plugin evaluates the very expression that ``derive/`` and the other engines use.

The library is compiled by ``$CC`` (default ``gcc``) against the headers and ``libmujoco`` of the
installed ``mujoco`` wheel and kept as ``<cache>/mujoco/combistab_tyres-<digest>.so``, the digest
covering the source and the wheel's library path (so another MuJoCo version builds its own).

Steer input (lateral runs): the instance's ``steered`` attribute flags each wheel (from the
vehicle's :attr:`~combistab.scenarios.Vehicle.steered_axles`, in every model), and a model
driven by a :class:`~combistab.scenarios.SteerInput` also carries its table as the custom
``<numeric>`` element :data:`STEER_NUMERIC` (:func:`steer_table`), named by the instance's ``steer``
attribute. The plugin copies and checks the table in its ``init`` and evaluates delta(t) at
``d->time`` in every evaluation: MuJoCo's RK4 sets ``d->time`` to each stage's own time (t, t + h/2,
t + h/2, t + h; checked on mujoco 4.2.0 and tested), so no stage sees a held value. Why a numeric
element rather than a config attribute: MuJoCo parses it into doubles of the model
(``model.numeric_data``; the printed ``repr`` round-trips exactly), the plugin reads it without
parsing text of its own, and the same MJCF serves an exported model. A steered run compiles its
own model (7 ms for a 20 s table of 4001 knots); ``init`` copies the table into the plugin data of
each ``MjData``, so threads share nothing mutable.
"""

from __future__ import annotations

import ctypes
import re
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from combistab.derive import CompilationError, cached_shared_library, default_cache_dir

from ._tyre import TYRE_MODELS

PLUGIN_NAME = "combistab.tyres"
"""The plugin's registered name (MJCF ``plugin="..."``)."""

INSTANCE_NAME = "tyres"
"""The name of the plugin instance in the generated MJCF."""

STATE_FIELDS = ("speed", "rate", "trouble", "trouble_time", "drive", "drift", "residual", "steer")
"""The plugin state's leading entries (then tan(slip) per wheel, then each wheel's force [N]):
V [m/s], the held speed correction a [m/s^2], the first trouble's code (0 none, 1 a wheel rolls
back, 2 a non-finite force) and time [s], the last drive force D [N], the last step's drift of
u0 - V before the projection and what was left after it [m/s], the last evaluation's steer
angle delta [rad] (0 without a table). A steered wheel's tan(slip) is tan(alpha - delta)."""

STEER_NUMERIC = "combistab.steer"
"""The name of the custom ``<numeric>`` element holding a model's steer table (:func:`steer_table`)."""

TROUBLE_ROLLING_BACK, TROUBLE_NON_FINITE = 1, 2

_TEMPLATE = Path(__file__).with_name("_mujoco_tyre_plugin.c")
_LAWS_MARKER = "/* COMBISTAB_TYRE_LAWS: N_LAWS, law_names[], law_functions[] (double t, Q, C, mu) -> S [N] */"


def _c_identifier(name: str) -> str:
    return "law_" + re.sub(r"\W", "_", name)


def tyre_law_source() -> str:
    """C of every registered tyre law as ``double law_<name>(t, Q, C, mu)`` [N], with the tables
    ``N_LAWS``, ``law_names`` and ``law_functions`` the plugin looks a wheel's law up in."""
    import sympy

    t, load, stiffness, mu = sympy.symbols("t Q C mu", real=True)
    lines, names = [], list(TYRE_MODELS)
    for name in names:
        expression = TYRE_MODELS[name].lateral_force(t, load, stiffness, mu)
        definitions, (force,) = sympy.cse(expression, symbols=sympy.numbered_symbols("c"))
        lines += [f"/* {name}: the plug-in's lateral_force(t, Q, C, mu), printed by sympy.ccode */"]
        lines += [f"static double {_c_identifier(name)}(double t, double Q, double C, double mu) {{"]
        lines += [f"  const double {symbol} = {sympy.ccode(value)};" for symbol, value in definitions]
        lines += [f"  return {sympy.ccode(force)};", "}"]
    lines += [
        f"#define N_LAWS {len(names)}",
        "static const char* const law_names[N_LAWS] = {" + ", ".join(f'"{n}"' for n in names) + "};",
        "static double (*const law_functions[N_LAWS])(double, double, double, double) = {"
        + ", ".join(_c_identifier(n) for n in names)
        + "};",
    ]
    return "\n".join(lines)


def plugin_source() -> str:
    """The plugin's complete C source: the template with the generated laws in place."""
    template = _TEMPLATE.read_text()
    if _LAWS_MARKER not in template:
        raise RuntimeError(f"{_TEMPLATE} has lost its laws marker (a bug of this package)")
    return template.replace(_LAWS_MARKER, tyre_law_source())


def _mujoco_library() -> Path:
    """The wheel's ``libmujoco.so.<version>`` (the one the Python bindings load)."""
    folder = Path(mujoco.__file__).parent
    candidates = sorted(folder.glob("libmujoco.so.*")) or sorted(folder.glob("libmujoco*.so*"))
    if not candidates:
        raise CompilationError(f"no libmujoco shared library in {folder}: cannot build {PLUGIN_NAME}")
    return candidates[0]


def _compile_flags() -> tuple[str, ...]:
    """Include the wheel's headers (``<mujoco/mujoco.h>``), link its libmujoco by path with an rpath
    to its folder, so that the plugin registers into the very library the bindings use."""
    library = _mujoco_library()
    # No fused multiply-adds (the default on targets that have them): the steer table's cubic is
    # then evaluated with SteerInput.angle's rounding.
    return (
        "-ffp-contract=off",
        "-I",
        str(Path(mujoco.HEADERS_DIR).parent),
        str(library),
        f"-Wl,-rpath,{library.parent}",
    )


def plugin_library(cache_dir: Path | None = None) -> Path:
    """The compiled plugin, built when absent (:class:`CompilationError` without a C compiler).

    ``cache_dir``: the folder of the derivation cache (default :func:`default_cache_dir`); the
    library goes into its sibling ``mujoco/``.
    """
    folder = (cache_dir or default_cache_dir()).parent / "mujoco"
    try:
        return cached_shared_library(plugin_source(), folder, "combistab_tyres", _compile_flags())
    except CompilationError as error:
        raise CompilationError(
            f"building the MuJoCo plugin {PLUGIN_NAME}: {error}; the mujoco engine runs without a "
            "compiler as forces='python' (a Python callback)"
        ) from None


def load_plugin(cache_dir: Path | None = None) -> Path:
    """Build (if needed) and register the plugin with MuJoCo in this process; its library's path.

    Loading the same library again is harmless (the loader returns the loaded one), and so is
    the same build under another cache folder (the same file name, a digest of the source: the
    loaded one is returned). MuJoCo registers a plugin name once per process: with another
    library already loaded (an exported ``combistab_tyres.so``, perhaps of another version),
    :class:`PluginConflictError`.
    """
    library = plugin_library(cache_dir)
    same = _loaded_copy(library.name)
    if same is not None:
        # The same digest (source and flags) built under another cache folder: the same plugin,
        # already registered.
        return same
    try:
        mujoco.mj_loadPluginLibrary(str(library))
    except mujoco.FatalError as error:
        if "already registered" not in str(error):
            raise
        raise PluginConflictError(
            f"{PLUGIN_NAME} is already registered in this process from another library than {library} "
            "(an exported combistab_tyres.so loaded by mujoco.mj_loadPluginLibrary?): MuJoCo keeps one "
            "plugin per name, so use one library per process"
        ) from None
    return library


def _loaded_copy(file_name: str) -> Path | None:
    """The path of a library called ``file_name`` this process has loaded already (Linux's
    ``/proc/self/maps``), or None (also where there is no such file)."""
    try:
        lines = Path("/proc/self/maps").read_text().splitlines()
    except OSError:
        return None
    for line in lines:
        path = line.split(maxsplit=5)[-1] if line.count(" ") >= 5 else ""
        if path.endswith("/" + file_name):
            return Path(path)
    return None


class PluginConflictError(RuntimeError):
    """Another library registered ``combistab.tyres`` in this process first."""


@dataclass(frozen=True)
class PluginWheel:
    """One lumped wheel as the plugin's ``wheels`` attribute lists it (lengths m, N, N/rad), and
    whether the steer angle turns it (the ``steered`` attribute)."""

    body: str
    law: str
    x_m: float
    y_m: float
    load_N: float
    cornering_stiffness_N_per_rad: float
    mu: float
    steered: bool = False

    def tokens(self) -> str:
        values = (self.x_m, self.y_m, self.load_N, self.cornering_stiffness_N_per_rad, self.mu)
        return " ".join([self.body, self.law, *(repr(float(v)) for v in values)])


def plugin_config(
    wheels: list[PluginWheel], speed_mps: float, baumgarte_per_s: float, *, steer: bool = False
) -> dict[str, str]:
    """The instance's attributes (MJCF ``<config key=... value=.../>``), in the plugin's units;
    ``steer``: the model carries a steer table (the numeric :data:`STEER_NUMERIC`)."""
    config = {
        "wheels": "  ".join(w.tokens() for w in wheels),
        "speed": repr(float(speed_mps)),
        "baumgarte": repr(float(baumgarte_per_s)),
        "steered": " ".join("1" if w.steered else "0" for w in wheels),
    }
    if steer:
        config["steer"] = STEER_NUMERIC
    return config


def steer_table(steer) -> np.ndarray:
    """(1 + 2 n,) the numbers of the :data:`STEER_NUMERIC` element for a
    :class:`~combistab.scenarios.SteerInput`: h [s], the n knot angles [rad], the n rates [rad/s]."""
    return np.concatenate(([steer.step_s], steer.angles_rad, steer.rates_rad_per_s)).astype(float)


def steer_angle_function(library: Path, steer):
    """t [s] -> delta [rad]: the plugin library's own evaluation of ``steer``'s table (for tests)."""
    function = ctypes.CDLL(str(library)).combistab_steer_angle
    function.restype = ctypes.c_double
    function.argtypes = [ctypes.POINTER(ctypes.c_double), ctypes.c_int, ctypes.c_double, ctypes.c_double]
    table = np.ascontiguousarray(np.concatenate((steer.angles_rad, steer.rates_rad_per_s)), dtype=float)
    pointer = table.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
    n, h = len(steer.angles_rad), steer.step_s

    def angle(t: float) -> float:
        return function(pointer, n, h, float(t))

    angle.table = table  # keeps the buffer alive with the function
    return angle


def lateral_force_function(library: Path, law: str):
    """(tan_slip, Q, C, mu) -> S [N]: the plugin library's compiled ``law`` (for tests and tools)."""
    names = list(TYRE_MODELS)
    if law not in names:
        raise ValueError(f"Invalid tyre model {law!r}. Valid names: {sorted(names)}")
    function = ctypes.CDLL(str(library)).combistab_lateral_force
    function.restype = ctypes.c_double
    function.argtypes = [ctypes.c_int] + [ctypes.c_double] * 4
    index = names.index(law)
    return lambda tan_slip, load, stiffness, mu: function(index, tan_slip, load, stiffness, mu)
