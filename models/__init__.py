"""Bundled MJCF airframes (data package; installed as ``quad_mj.models``)."""
