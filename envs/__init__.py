"""COMAN scenario envs (Brax ``Env`` API on MuJoCo MJX); ``envs.registry.make_env`` builds them."""

from envs.quiet_mjx import import_mjx as _import_mjx

_import_mjx()
