"""Time-domain engines for combination vehicles, and the one tyre plug-in they all share.

``make_engine(name, vehicle)`` builds an engine from ``ENGINES``: ``native`` (SciPy on the
generated full equations), ``truncated`` (the order-3/5 truncated form), ``exudyn`` and
``mujoco`` (each built from the vehicle file and the tyre plug-in alone). Every engine and
``derive/`` use the same registered tyre model. Also: growth rates and onset speeds from runs,
the disturbance threshold below V_c (Fig. 5), and periodic orbits by shooting.
"""

from ._engine import Engine as Engine
from ._engine import RunResult as RunResult
from ._engine import Status as Status
from ._onset import GrowthRate as GrowthRate
from ._onset import Onset as Onset
from ._onset import growth_rate as growth_rate
from ._onset import onset_speed as onset_speed
from ._registry import CROSS_CHECK_ENGINES as CROSS_CHECK_ENGINES
from ._registry import ENGINES as ENGINES
from ._registry import make_engine as make_engine
from ._schallamach_turner import SchallamachTurner as SchallamachTurner
from ._shooting import PeriodicOrbit as PeriodicOrbit
from ._shooting import ShootingError as ShootingError
from ._shooting import periodic_orbit as periodic_orbit
from ._threshold import Threshold as Threshold
from ._threshold import ThresholdRun as ThresholdRun
from ._threshold import classify as classify
from ._threshold import critical_direction as critical_direction
from ._threshold import critical_mode as critical_mode
from ._threshold import disturbance_threshold as disturbance_threshold
from ._tyre import TYRE_MODELS as TYRE_MODELS
from ._tyre import TyreModel as TyreModel
from ._tyre import tyre_model as tyre_model

__all__ = [
    "CROSS_CHECK_ENGINES",
    "ENGINES",
    "Engine",
    "GrowthRate",
    "Onset",
    "RunResult",
    "SchallamachTurner",
    "Status",
    "TYRE_MODELS",
    "TyreModel",
    "PeriodicOrbit",
    "ShootingError",
    "Threshold",
    "ThresholdRun",
    "classify",
    "critical_direction",
    "critical_mode",
    "disturbance_threshold",
    "growth_rate",
    "make_engine",
    "onset_speed",
    "periodic_orbit",
    "tyre_model",
]
