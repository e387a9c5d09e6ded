from envs.quiet_mjx import import_mjx as _import_mjx  # MJX without its "Failed to import warp" lines

_import_mjx()
