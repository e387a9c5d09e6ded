"""COMAN scenario envs (Brax ``Env`` API on MuJoCo MJX); ``envs.registry.make_env`` builds them."""

from envs.quiet_mjx import import_mjx as _import_mjx
from envs.xla_cpu import widen_intra_op_pool as _widen_intra_op_pool

_widen_intra_op_pool()  # before JAX starts its CPU client
_import_mjx()
