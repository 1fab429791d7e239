"""``musician new-plugin``: a new plugin package, written from the templates in ``templates/``.

The package is a complete, conforming plugin built on the core's shared helpers: a tuned bar on a
spring struck by a one-joint striker, in MuJoCo or PyBullet. Untouched it installs with pip and
passes ``musician check``, ``musician run`` and its own pytest. Templates are filled with
:class:`string.Template` (``$name``, ``$package``, ``$dist``, ``$backend``); ``PACKAGE`` in a
path is the package name, and ``model_<backend>.py.tmpl`` becomes ``model.py``.
"""

from __future__ import annotations

import keyword
import re
import shutil
import string
from importlib import resources
from pathlib import Path

from musician.errors import ConfigError, OutputError

BACKENDS = ("mujoco", "pybullet")
"""Engines the scaffold can target."""

MAX_CONTACT_FORCE_N = {"mujoco": 20.0, "pybullet": 60.0}
"""Default safety limit on the bar per engine, N: about 1.5-2 times a full strike's peak in that
engine (9.7 N in MuJoCo, 39.7 N in PyBullet; contact forces differ, see docs/engines.md)."""
FULL_SCALE_VELOCITY_M_S = {"mujoco": 0.5, "pybullet": 1.2}
"""Bar velocity that sounds at full scale, per engine (a full strike gives 0.33 m/s in MuJoCo,
0.80 m/s in PyBullet, whose contacts are stiffer)."""

MAX_NAME_LENGTH = 64
"""The longest plugin name (characters): it names a folder, a package and a distribution."""

RESERVED_NAMES = ("backends",)
"""Names taken by the core itself (its ``musician_backends`` package), installed or not."""

TARGET_VELOCITIES = (100, 50, 80, 30, 120, 60)
"""MIDI velocities of the default target's notes, one every 0.4 s from 0.3 s."""


def package_names(name: str) -> dict[str, str]:
    """Template values for plugin ``name``: ``name`` (the entry point), ``package``
    (``musician_<name>``) and ``dist`` (``musician-<name>`` with dashes)."""
    if len(name) > MAX_NAME_LENGTH:
        raise ConfigError(f"plugin name {name[:20]!r}... is {len(name)} characters long; at most "
                          f"{MAX_NAME_LENGTH} are allowed", hint="choose a shorter name, e.g. glass_bells")
    if not re.fullmatch(r"[a-z][a-z0-9_]*", name) or keyword.iskeyword(name):
        raise ConfigError(f"plugin name {name!r} is not a lower-case Python identifier",
                          hint="use letters, digits and underscores, e.g. glass_bells")
    if name.endswith("_"):  # musician-<name> with dashes would end in one: not a distribution name
        raise ConfigError(f"plugin name {name!r} ends with an underscore, which its distribution "
                          f"name (musician-{name.replace('_', '-')}) may not",
                          hint=f"e.g. {name.rstrip('_')}")
    return {"name": name, "package": f"musician_{name}", "dist": f"musician-{name.replace('_', '-')}",
            "title": name.replace("_", " ")}


def check_name_is_free(name: str) -> None:
    """ConfigError if ``name`` is reserved by the core or is the name (or package,
    ``musician_<name>``) of an installed plugin: a second package under that name would clash."""
    import importlib.util

    from musician.registry import PluginRegistry

    taken = name in RESERVED_NAMES or name in PluginRegistry().plugins
    try:
        taken = taken or importlib.util.find_spec(f"musician_{name}") is not None
    except (ImportError, ValueError):  # a broken package of that name is taken too
        taken = True
    if taken:
        raise ConfigError(f"plugin name {name!r} is already taken by an installed plugin or the "
                          f"core (package musician_{name})", hint="choose another name; "
                          "`musician plugins` lists the installed ones")


def write_plugin(name: str, directory: Path, backend: str = "mujoco") -> Path:
    """Write the package of plugin ``name`` into ``directory / name``; returns that folder.

    Raises :class:`ConfigError` for a bad, overlong or taken name (:func:`check_name_is_free`)
    or backend, or a folder that already exists, and
    :class:`~musician.errors.OutputError` for a ``directory`` that cannot be written (then nothing
    of the package is left behind).
    """
    if backend not in BACKENDS:
        raise ConfigError(f"unknown backend {backend!r}", hint=f"choose one of {', '.join(BACKENDS)}")
    values = {**package_names(name), "backend": backend,
              "max_force": repr(MAX_CONTACT_FORCE_N[backend]),
              "full_scale": repr(FULL_SCALE_VELOCITY_M_S[backend])}
    check_name_is_free(name)
    root = Path(directory) / name
    try:
        if root.is_symlink() and not root.exists():
            raise ConfigError(f"{str(root)!r} is a broken symbolic link",
                              hint="remove the link or choose another --dir")
        if root.exists():
            raise ConfigError(f"{str(root)!r} already exists", hint="choose another --dir or name")
    except OSError as exc:  # a --dir name too long for the file system
        raise OutputError(f"cannot use --dir {str(directory)[:80]!r}: {exc.strerror or exc}",
                          hint="choose a shorter path") from None
    from musician.audio_io import atomic_write_text

    templates = resources.files("musician.scaffold") / "templates"
    try:
        for source, relative in _walk(templates, ""):
            if relative.endswith(".py.tmpl") and "/model_" in f"/{relative}":
                if not relative.endswith(f"model_{backend}.py.tmpl"):
                    continue
                relative = relative.replace(f"model_{backend}.py.tmpl", "model.py.tmpl")
            relative = relative.replace("PACKAGE", values["package"]).replace("NAME", name)
            target = root / relative.removesuffix(".tmpl")  # tests/test_<name>_*.py: no clash
            # with another plugin's tests in one pytest run
            atomic_write_text(target, string.Template(source.read_text(encoding="utf-8"))
                              .substitute(values))
        write_target(root / values["package"] / "data" / "target.mid")
    except OutputError:
        shutil.rmtree(root, ignore_errors=True)  # no half-written package to refuse next time
        raise
    return root


def write_target(path: Path, pitch: int = 69) -> Path:
    """The default target: six notes of ``pitch`` (the bar's default note, A4) at varied
    velocities, as a MIDI file."""
    from musician.audio_io import write_score
    from musician.types import NoteEvent, Score

    notes = [NoteEvent(0.3 + 0.4 * i, pitch, float(v), 0.3) for i, v in enumerate(TARGET_VELOCITIES)]
    return write_score(path, Score(tuple(notes)))


def _walk(folder, prefix: str):
    for entry in sorted(folder.iterdir(), key=lambda e: e.name):
        relative = f"{prefix}{entry.name}"
        if entry.is_dir():
            if entry.name != "__pycache__":
                yield from _walk(entry, relative + "/")
        elif entry.name.endswith(".tmpl"):
            yield entry, relative
