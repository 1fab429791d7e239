"""musician-glass-harp: an example musician plugin on PyBullet, three tuned glasses struck by a
hammer that slides on a rail."""

__version__ = "0.1.0"
