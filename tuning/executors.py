"""The pluggable maps live in the package (fepf_pymunk.executors), shared by compare,
contacts and the GA; this name is kept for scripts that import it from here."""

from fepf_pymunk.executors import DaskMap, ProcessMap, SerialMap, die_with_parent, make_map

__all__ = ["DaskMap", "ProcessMap", "SerialMap", "die_with_parent", "make_map"]
