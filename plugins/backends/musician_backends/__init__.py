"""Physics backends for musician: MuJoCo (``"mujoco"``) and PyBullet (``"pybullet"``).

How bodies, links, joints and actuators are named in each engine is in ``docs/engines.md``.
Both implement :class:`musician.PhysicsBackend` (including the ``bodies`` filter of
``max_contact_force_n``), plus ``body_names()``. The engines are imported lazily (inside
methods), so importing this package, or listing plugins, stays fast.

Modules:

- :mod:`musician_backends.mujoco_backend`: :class:`MujocoBackend`, which merges the MJCF fragments
  of all model parts into one document.
- :mod:`musician_backends.pybullet_backend`: :class:`PybulletBackend`, one ``DIRECT`` client per
  instance, with the passive springs and position motors of the model parts applied per step;
  helpers ``load_urdf_string`` (named joints and links from URDF text), ``import_pybullet``
  (the engine without its banner) and ``PybulletBackend.set_motor_forces`` (per-command motor
  force).
- :mod:`musician_backends.test_scene`: a spring-loaded hinged key struck by a falling striker,
  described for both engines; the shared test scene of the two backends.
- :mod:`musician_backends.plugin`: registration.
"""

from musician_backends.mujoco_backend import MujocoBackend
from musician_backends.pybullet_backend import PybulletBackend, import_pybullet, load_urdf_string

__all__ = ["MujocoBackend", "PybulletBackend", "import_pybullet", "load_urdf_string"]
