"""Time-domain engines for combination vehicles, and the one tyre plug-in they all share.

``make_engine(name, vehicle)`` builds an engine from ``ENGINES``: ``native`` (SciPy on the
generated full equations), ``truncated`` (the order-3/5 truncated form), ``exudyn`` and
``mujoco`` (each built from the vehicle file and the tyre plug-in alone). Every engine and
``derive/`` use the same registered tyre model. Also: growth rates and onset speeds from runs,
the disturbance threshold below V_c (Fig. 5), periodic orbits by shooting, and AUTO-07p
continuation: Hopf points, cycle branches, folds, generalized-Hopf points.
"""

from ._auto import AutoError as AutoError
from ._auto import AutoNotInstalledError as AutoNotInstalledError
from ._auto_cycles import ContinuationResult as ContinuationResult
from ._auto_cycles import ContinuationSettings as ContinuationSettings
from ._auto_cycles import Cycle as Cycle
from ._auto_cycles import CycleBranch as CycleBranch
from ._auto_cycles import HopfPoint as HopfPoint
from ._auto_cycles import continuation as continuation
from ._auto_cycles import model_continuation as model_continuation
from ._auto_generalized_hopf import GeneralizedHopfResult as GeneralizedHopfResult
from ._auto_generalized_hopf import generalized_hopf as generalized_hopf
from ._auto_shooting import ShootingComparison as ShootingComparison
from ._auto_shooting import shooting_check as shooting_check
from ._critical_mode import critical_direction as critical_direction
from ._critical_mode import critical_mode as critical_mode
from ._critical_mode import critical_mode_envelope as critical_mode_envelope
from ._engine import Engine as Engine
from ._engine import Motion as Motion
from ._engine import RunResult as RunResult
from ._engine import Status as Status
from ._export import EXPORTERS as EXPORTERS
from ._export import export_model as export_model
from ._onset import GrowthRate as GrowthRate
from ._onset import Onset as Onset
from ._onset import growth_rate as growth_rate
from ._onset import kick_state as kick_state
from ._onset import onset_duration_s as onset_duration_s
from ._onset import onset_speed as onset_speed
from ._onset import suitable_method as suitable_method
from ._registry import CROSS_CHECK_ENGINES as CROSS_CHECK_ENGINES
from ._registry import ENGINES as ENGINES
from ._registry import make_engine as make_engine
from ._schallamach_turner import SchallamachTurner as SchallamachTurner
from ._search import Deadline as Deadline
from ._search import EngineRunFailed as EngineRunFailed
from ._search import SearchFailed as SearchFailed
from ._search import SearchTimeout as SearchTimeout
from ._shooting import PeriodicOrbit as PeriodicOrbit
from ._shooting import ShootingError as ShootingError
from ._shooting import articulation_bounds as articulation_bounds
from ._shooting import periodic_orbit as periodic_orbit
from ._threshold import Threshold as Threshold
from ._threshold import ThresholdRun as ThresholdRun
from ._threshold import classify as classify
from ._threshold import disturbance_threshold as disturbance_threshold
from ._tyre import TYRE_MODELS as TYRE_MODELS
from ._tyre import TyreModel as TyreModel
from ._tyre import tyre_model as tyre_model
from ._validity import ARTICULATION_LIMIT_RAD as ARTICULATION_LIMIT_RAD
from ._validity import ModelLimits as ModelLimits
from ._validity import Validity as Validity
from ._validity import amplitude_validity as amplitude_validity
from ._validity import branch_problems as branch_problems
from ._validity import prediction_validity as prediction_validity
from ._validity import prediction_validity_lines as prediction_validity_lines

__all__ = [
    "AutoError",
    "AutoNotInstalledError",
    "ContinuationResult",
    "ContinuationSettings",
    "Cycle",
    "CycleBranch",
    "GeneralizedHopfResult",
    "HopfPoint",
    "ShootingComparison",
    "continuation",
    "generalized_hopf",
    "model_continuation",
    "shooting_check",
    "CROSS_CHECK_ENGINES",
    "ENGINES",
    "Engine",
    "GrowthRate",
    "Onset",
    "Motion",
    "RunResult",
    "SchallamachTurner",
    "Status",
    "TYRE_MODELS",
    "TyreModel",
    "ARTICULATION_LIMIT_RAD",
    "ModelLimits",
    "Validity",
    "amplitude_validity",
    "branch_problems",
    "prediction_validity",
    "prediction_validity_lines",
    "PeriodicOrbit",
    "Deadline",
    "EngineRunFailed",
    "SearchFailed",
    "SearchTimeout",
    "ShootingError",
    "Threshold",
    "ThresholdRun",
    "classify",
    "critical_direction",
    "critical_mode",
    "critical_mode_envelope",
    "disturbance_threshold",
    "growth_rate",
    "make_engine",
    "onset_duration_s",
    "onset_speed",
    "suitable_method",
    "kick_state",
    "articulation_bounds",
    "periodic_orbit",
    "tyre_model",
]
