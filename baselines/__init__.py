"""The seeds' controllers as baseline policies: :func:`make_controller` builds one by name with the default gains
of ``gains.yaml``; :class:`ControllerPolicy` and :func:`attach_controller` run it in the
environments (``ControllerDrive``: as the env's sub-step controller)."""

from armbench.baselines.base import Controller
from armbench.baselines.batched import batched_controller, batched_drive
from armbench.baselines.ctc import ComputedTorqueController
from armbench.baselines.dob_ismc import DisturbanceObserver, DOBIntegralSMC
from armbench.baselines.fuzzy_hybrid import FuzzyHybridController
from armbench.baselines.pid import PIDController
from armbench.baselines.policy import ControllerDrive, ControllerPolicy, attach_controller
from armbench.baselines.registry import CONTROLLERS, accepted_gains, default_gains, make_controller
from armbench.baselines.smc import ChatteringFreeSMC, SlidingModeController

__all__ = [
    "CONTROLLERS",
    "ChatteringFreeSMC",
    "ComputedTorqueController",
    "Controller",
    "ControllerDrive",
    "ControllerPolicy",
    "DOBIntegralSMC",
    "DisturbanceObserver",
    "FuzzyHybridController",
    "PIDController",
    "SlidingModeController",
    "accepted_gains",
    "attach_controller",
    "batched_controller",
    "batched_drive",
    "default_gains",
    "make_controller",
]
