"""Thin applications (installed as ``quad_mj.apps``): the CLI and the viewer."""
