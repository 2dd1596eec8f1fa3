"""cubli-mj: a MuJoCo testbed for reaction-wheel and ball-balancing robots.

Importing the package is cheap (no MuJoCo import); the heavy modules are imported where they are used.
"""

__version__ = "0.1.0"
