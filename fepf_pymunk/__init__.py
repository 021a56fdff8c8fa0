"""fepf-pymunk: cooperative UAV collision avoidance with fuzzy enhanced potential fields on pymunk."""

__version__ = "0.1.0"
