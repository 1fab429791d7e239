"""MuJoCo's warnings go to Python's logging, never to ``MUJOCO_LOG.TXT`` in the current directory.

MuJoCo's default warning handler prints the warning and appends it to ``MUJOCO_LOG.TXT`` in the
working directory. :func:`route_mujoco_warnings` installs a handler that logs it instead (logger
``musician_backends.mujoco``, level WARNING), once per process, unless one is already set.
Instabilities themselves are still recorded in ``MjData.warning``, where the backend checks them.
"""

from __future__ import annotations

import logging

log = logging.getLogger("musician_backends.mujoco")


def _log_warning(message: str) -> None:
    log.warning("MuJoCo: %s", " ".join(str(message).split()))


def route_mujoco_warnings() -> None:
    """Install the logging warning handler if no user handler is set (idempotent)."""
    import mujoco

    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(_log_warning)
