"""Registration of the ``backends`` plugin: the physics backends ``mujoco`` and ``pybullet``.

Instrument plugins name one with ``registrar.uses_backend("mujoco")``; the runner builds it as
``Backend()``. Importing this module does not import either engine.
"""

from __future__ import annotations

import musician
from musician_backends.mujoco_backend import MujocoBackend
from musician_backends.pybullet_backend import PybulletBackend


@musician.hookimpl
def register_components(registrar) -> None:
    """Register the two backends under their global names."""
    registrar.backend("mujoco", MujocoBackend)
    registrar.backend("pybullet", PybulletBackend)
