"""Bundled YAML configs (data package; installed as ``quad_mj.configs``)."""
