"""quad-mj: GFTSM-RBF finite-time quadrotor control (Ma, Han, Ding 2023) on MuJoCo."""

__version__ = "0.1.0"
