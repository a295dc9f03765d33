"""One derivation: vehicle file -> Kane's equations -> truncated form -> generated code, cached.

:func:`derive` returns a :class:`Derivation` holding the loaded generated modules (``full`` and
``truncated``, see :mod:`._codegen`), the paths of every written file, and what it cost. Results
are cached on disk under a key that hashes the symbolic model (bodies, points, tyres, their
symbols), the order and the source of this package, so a second run loads the generated files
instead of deriving again; ``use_cache=False`` forces a cold derivation (and refreshes the cache).

Files in a derivation's folder: ``full.py``, ``truncated.py`` (with its arrays ``truncated.npz``),
``model.c``, ``equations.txt``, ``equations.tex``, ``equations.json`` and ``stats.json``.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import os
import resource
import shutil
import tempfile
import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from types import ModuleType

import numpy as np
import sympy
from combistab.scenarios import Vehicle

from ._chain_kane import form_chain_kane_equations
from ._codegen import c_source, expressions_digest, full_source, truncated_program, truncated_source
from ._kane import KaneEquations, form_kane_equations
from ._model import MultibodyModel
from ._truncation import truncate
from ._vehicle_model import parameter_values, vehicle_model
from ._writer import json_document, latex_document, node_names, operation_count, text_document

KANE_ROUTES = {"chain": form_chain_kane_equations, "sympy": form_kane_equations}
"""How Kane's equations are formed: along the chain (:mod:`._chain_kane`, the default) or by SymPy's
generic ``KanesMethod`` (:mod:`._kane`, the reference; its cost grows about 3x per unit)."""

FILES = (
    "full.py",
    "truncated.py",
    "truncated.npz",
    "model.c",
    "equations.txt",
    "equations.tex",
    "equations.json",
    "stats.json",
)


def default_cache_dir() -> Path:
    """``$COMBISTAB_CACHE/derive``, else ``~/.cache/combistab/derive``."""
    root = os.environ.get("COMBISTAB_CACHE")
    return Path(root) / "derive" if root else Path.home() / ".cache" / "combistab" / "derive"


@dataclass(frozen=True)
class DerivationStats:
    """What a derivation produced and cost (the cold run's figures are kept with the cache).

    ``terms_per_equation`` counts monomials per state equation; the operation counts are those of
    the straight-line program (:func:`._writer.operation_count`) for the coefficients and for the
    p definitions; times in s; memory in MiB: the peak resident set of the process that derived
    (``combistab derive`` runs in a fresh process, so there it is the derivation's own peak).
    """

    order: int
    terms_per_equation: list[int]
    coefficient_operations: int
    definition_operations: int
    generated_parameters: int
    kane_seconds: float
    truncation_seconds: float
    codegen_seconds: float
    total_seconds: float
    peak_memory_mib: float

    @property
    def total_operations(self) -> int:
        return self.coefficient_operations + self.definition_operations


@dataclass(frozen=True)
class Derivation:
    """The generated code of one model at one order, loaded and ready to evaluate."""

    name: str
    order: int
    states: tuple[str, ...]
    parameters: tuple[str, ...]
    directory: Path
    digest: str
    cache_hit: bool
    seconds: float
    stats: DerivationStats
    full: ModuleType
    truncated: ModuleType

    def parameter_vector(self, values: Mapping[sympy.Symbol | str, float]) -> np.ndarray:
        """p in :attr:`parameters` order from a mapping of symbols (or names) to numbers."""
        by_name = {str(k): float(v) for k, v in values.items()}
        missing = [name for name in self.parameters if name not in by_name]
        if missing:
            raise ValueError(f"missing parameter values: {missing}")
        return np.array([by_name[name] for name in self.parameters])


def model_description(model: MultibodyModel) -> str:
    """A canonical text of the symbolic model (what the derivation's result depends on)."""
    lines = [f"forward_speed {sympy.srepr(model.forward_speed)}"]
    for b in model.bodies:
        lines.append(
            f"body {b.name} parent={b.parent} joint_x={sympy.srepr(b.joint_x)} cm_x={sympy.srepr(b.cm_x)} "
            f"mass={sympy.srepr(b.mass)} inertia={sympy.srepr(b.yaw_inertia)}"
        )
    for p in model.points.values():
        lines.append(f"point {p.name} {p.body} {sympy.srepr(p.x)} {sympy.srepr(p.y)}")
    for t in model.tyres:
        lines.append(
            f"tyre {t.point} {t.model.name} {sympy.srepr(t.load)} {sympy.srepr(t.cornering_stiffness)} "
            f"{sympy.srepr(t.friction)} steer={sympy.srepr(t.steer)}"
        )
    return "\n".join(lines)


def _source_digest() -> str:
    """sha256 of the code the generated files depend on (its changes invalidate the cache).

    That is derive/'s own modules and the tyre plug-in (the interface, its arithmetic and every
    registered model's module), not the engines or the benchmarks.
    """
    import inspect

    from combistab.engines import _tyre, _tyre_math
    from combistab.engines._tyre import TYRE_MODELS

    paths = sorted(Path(__file__).parent.glob("_*.py"))
    paths += [Path(inspect.getsourcefile(module)) for module in (_tyre, _tyre_math)]
    paths += sorted({Path(inspect.getsourcefile(type(model))) for model in TYRE_MODELS.values()})
    digest = hashlib.sha256()
    for path in paths:
        digest.update(path.name.encode() + path.read_bytes())
    return digest.hexdigest()


def _load_module(path: Path, name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _peak_memory_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _generate(model: MultibodyModel, order: int, route: str, digest: str, folder: Path) -> DerivationStats:
    start = time.perf_counter()
    equations: KaneEquations = KANE_ROUTES[route](model)
    kane_done = time.perf_counter()
    truncated = truncate(equations, order)
    truncation_done = time.perf_counter()
    title = f"{model.name}: truncated equations of motion"
    names = node_names(truncated)
    program = truncated_program(truncated, required=names.order)
    document = json_document(truncated, names)
    files = {
        "full.py": full_source(equations, digest),
        "truncated.py": truncated_source(truncated, digest),
        "model.c": c_source(equations, digest),
        "equations.txt": text_document(truncated, title, names),
        "equations.tex": latex_document(truncated, title, names),
        # Compact: with indent, json falls back from its C encoder (10 s for 8 units at order 5).
        "equations.json": json.dumps(document),
    }
    coefficient_ops, definition_ops = operation_count(truncated, names)
    done = time.perf_counter()
    stats = DerivationStats(
        order=order,
        terms_per_equation=[len(row.terms) for row in truncated.rows],
        coefficient_operations=coefficient_ops,
        definition_operations=definition_ops,
        generated_parameters=len(document["definitions"]),
        kane_seconds=kane_done - start,
        truncation_seconds=truncation_done - kane_done,
        codegen_seconds=done - truncation_done,
        total_seconds=done - start,
        peak_memory_mib=_peak_memory_mib(),
    )
    files["stats.json"] = json.dumps(asdict(stats), indent=1)
    for name, text in files.items():
        (folder / name).write_text(text)
    np.savez(folder / "truncated.npz", **program)
    return stats


def _complete(folder: Path) -> bool:
    """Whether a derivation folder holds every file of :data:`FILES`."""
    return all((folder / name).exists() for name in FILES)


def _install(staging: Path, folder: Path) -> None:
    """Move a finished ``staging`` folder to ``folder``, atomically (a folder is either complete or
    absent), never removing a complete one: another process may be loading it. The digest names
    the content, so a complete folder already there (installed meanwhile by a parallel worker, or
    kept by ``use_cache=False``) is as good as ours, and ours is discarded. An incomplete one (a
    crash of an old version) is renamed aside first, then removed."""
    for _ in range(3):
        if _complete(folder):
            return
        if folder.exists():
            aside = Path(tempfile.mkdtemp(prefix=".incomplete-", dir=folder.parent))
            try:
                os.replace(folder, aside / "folder")
            except FileNotFoundError:  # another process moved it aside first
                pass
            shutil.rmtree(aside, ignore_errors=True)
        try:
            staging.rename(folder)
            return
        except OSError:  # installed (or left incomplete) by another process since the check
            continue
    raise RuntimeError(f"could not install the derivation {folder} (it keeps changing under us)")


def derive_model(
    model: MultibodyModel,
    *,
    order: int,
    cache_dir: Path | None = None,
    use_cache: bool = True,
    kane_route: str = "chain",
) -> Derivation:
    """Derive (or load from the cache) the full and truncated equations of ``model``.

    ``kane_route`` picks how Kane's equations are formed (:data:`KANE_ROUTES`); both give the
    same equations, the generic ``"sympy"`` route only more slowly. ``use_cache=False`` derives
    again (cold) but keeps a complete folder of the same digest that is already there: other
    processes may be loading it, and the digest names its content.
    """
    if order not in (3, 5):
        raise ValueError(f"order must be 3 or 5, got {order!r}")
    if kane_route not in KANE_ROUTES:
        raise ValueError(f"Invalid kane_route {kane_route!r}. Valid values: {list(KANE_ROUTES)}")
    start = time.perf_counter()
    digest = expressions_digest(
        model_description(model), f"order={order}", f"kane={kane_route}", _source_digest()
    )
    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    folder = cache / f"{digest[:20]}-order{order}"
    hit = use_cache and _complete(folder)
    if not hit:
        cache.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=".staging-", dir=cache))
        try:
            _generate(model, order, kane_route, digest, staging)
            _install(staging, folder)
        finally:
            if staging.exists():
                shutil.rmtree(staging)
    stats = DerivationStats(**json.loads((folder / "stats.json").read_text()))
    full = _load_module(folder / "full.py", f"combistab_generated_{digest[:20]}_full")
    truncated = _load_module(folder / "truncated.py", f"combistab_generated_{digest[:20]}_order{order}")
    return Derivation(
        name=model.name,
        order=order,
        states=tuple(full.STATES),
        parameters=tuple(full.PARAMETERS),
        directory=folder,
        digest=digest,
        cache_hit=hit,
        seconds=time.perf_counter() - start,
        stats=stats,
        full=full,
        truncated=truncated,
    )


def derive(
    vehicle: Vehicle,
    *,
    order: int,
    cache_dir: Path | None = None,
    use_cache: bool = True,
    kane_route: str = "chain",
) -> Derivation:
    """Derive the equations of a vehicle (see :func:`derive_model`)."""
    return derive_model(
        vehicle_model(vehicle), order=order, cache_dir=cache_dir, use_cache=use_cache, kane_route=kane_route
    )


def vehicle_parameter_vector(derivation: Derivation, vehicle: Vehicle) -> np.ndarray:
    """The numeric parameter vector p of ``vehicle`` for ``derivation``'s generated functions."""
    return derivation.parameter_vector(parameter_values(vehicle))
