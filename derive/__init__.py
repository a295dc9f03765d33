"""Symbolic Kane equations of combination vehicles and their truncated 3rd/5th-order form.

Pipeline: a vehicle file -> :func:`vehicle_model` (an AUTOSIM-like :class:`MultibodyModel`) ->
:func:`form_kane_equations` (SymPy's Kane's method) -> :func:`truncate` (eqn (2) built in
truncated-series arithmetic, constants folded into generated p_i) -> generated code
(:func:`derive`, cached on disk).
"""

from ._chain_kane import form_chain_kane_equations as form_chain_kane_equations
from ._closed_form import ClosedFormK3 as ClosedFormK3
from ._closed_form import k3_closed_form as k3_closed_form
from ._compiled import CompilationError as CompilationError
from ._compiled import CompiledRHS as CompiledRHS
from ._compiled import cached_shared_library as cached_shared_library
from ._compiled import compile_shared_library as compile_shared_library
from ._derivation import Derivation as Derivation
from ._derivation import DerivationStats as DerivationStats
from ._derivation import default_cache_dir as default_cache_dir
from ._derivation import derive as derive
from ._derivation import derive_model as derive_model
from ._derivation import vehicle_parameter_vector as vehicle_parameter_vector
from ._kane import KaneEquations as KaneEquations
from ._kane import form_kane_equations as form_kane_equations
from ._lateral_modes import LateralMode as LateralMode
from ._lateral_modes import ModalAnalysis as ModalAnalysis
from ._lateral_modes import lateral_modes as lateral_modes
from ._lateral_modes import least_damping_ratios as least_damping_ratios
from ._lateral_modes import vehicle_modal_analysis as vehicle_modal_analysis
from ._lateral_modes import yaw_rate_rows as yaw_rate_rows
from ._lateral_signals import PBS_YAW_RATE_THRESHOLD_RAD_S as PBS_YAW_RATE_THRESHOLD_RAD_S
from ._lateral_signals import PeakRatioDamping as PeakRatioDamping
from ._lateral_signals import half_cycle_peaks as half_cycle_peaks
from ._lateral_signals import overshoot as overshoot
from ._lateral_signals import peak_magnitude as peak_magnitude
from ._lateral_signals import peak_ratio as peak_ratio
from ._lateral_signals import peak_ratio_damping as peak_ratio_damping
from ._linear_stability import CriticalSpeed as CriticalSpeed
from ._linear_stability import critical_speed as critical_speed
from ._loading_sweep import GeneralizedHopf as GeneralizedHopf
from ._loading_sweep import LoadingSweep as LoadingSweep
from ._model import MultibodyModel as MultibodyModel
from ._normal_form import HopfNormalForm as HopfNormalForm
from ._normal_form import hopf_normal_form as hopf_normal_form
from ._predictions import HopfPrediction as HopfPrediction
from ._predictions import TruncatedSystem as TruncatedSystem
from ._predictions import predict as predict
from ._predictions import predict_system as predict_system
from ._steer_response import SteerModel as SteerModel
from ._steer_response import SteerResponse as SteerResponse
from ._truncation import SymmetryError as SymmetryError
from ._truncation import TruncatedEquations as TruncatedEquations
from ._truncation import truncate as truncate
from ._vehicle_model import SPEED as SPEED
from ._vehicle_model import STEER as STEER
from ._vehicle_model import parameter_values as parameter_values
from ._vehicle_model import vehicle_model as vehicle_model
