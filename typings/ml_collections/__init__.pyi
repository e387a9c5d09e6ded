# Minimal stub: ml_collections 1.1.0 ships no types, and pyright's inference of ConfigDict's recursive __getitem__ /
# __getattr__ depends on the order files are checked in. Its values are dynamic: Any.
from ml_collections.config_dict import ConfigDict as ConfigDict
from ml_collections.config_dict import FieldReference as FieldReference
from ml_collections.config_dict import FrozenConfigDict as FrozenConfigDict

__all__ = ("ConfigDict", "FieldReference", "FrozenConfigDict")
