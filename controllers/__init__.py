"""Controllers (installed as ``quad_mj.controllers``): the interface, the registry,
the paper's GFTSM-RBF and the conventional GFTSM baseline, and the standard baselines
``pid`` (PX4's cascaded PID) and ``se3`` (Lee et al.'s geometric controller)."""

from quad_mj.controllers.base import Controller, get_controller, load_module, register, registered

__all__ = ["Controller", "get_controller", "load_module", "register", "registered"]
