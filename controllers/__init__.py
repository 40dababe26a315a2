"""Controllers (installed as ``quad_mj.controllers``): the interface, the registry,
the paper's GFTSM-RBF and the conventional GFTSM baseline."""

from quad_mj.controllers.base import Controller, get_controller, load_module, register, registered

__all__ = ["Controller", "get_controller", "load_module", "register", "registered"]
