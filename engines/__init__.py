"""Time-domain engines for combination vehicles, and the one tyre plug-in they all share.

The engines themselves (Exudyn, MuJoCo, native SciPy, truncated equations) come with a later
issue; this package already holds the tyre models, because every engine and ``derive/`` must use
the same definition.
"""

from ._schallamach_turner import SchallamachTurner as SchallamachTurner
from ._tyre import TYRE_MODELS as TYRE_MODELS
from ._tyre import TyreModel as TyreModel
from ._tyre import tyre_model as tyre_model

__all__ = ["SchallamachTurner", "TYRE_MODELS", "TyreModel", "tyre_model"]
