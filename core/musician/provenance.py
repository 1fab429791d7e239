"""Fingerprints of the code a run was made with.

A run's ``meta.json`` records the package versions (:func:`musician.runner.versions`), but a
plugin's version does not change with every edit, so two runs of "0.1.0" may come from different
code. :func:`code_fingerprints` gives the SHA-256 of every file of the core package, the package
of the plugin's entry point and that of its backend (sources and data, not ``__pycache__``): ``meta.json`` keeps
them under ``code``, and a sweep that resumes warns about finished cells made with other code
(:func:`code_differences`), whose metrics would otherwise be reported beside this code's as if
they were one experiment's.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
from pathlib import Path
from typing import Any, Mapping

CORE_PACKAGE = "musician"


@functools.lru_cache(maxsize=None)
def package_fingerprint(package: str) -> str | None:
    """SHA-256 (hex) over the relative paths and contents of every file of the installed
    ``package`` (dotted names too; ``__pycache__`` and ``*.pyc`` left out), in sorted order, or
    of the module's one file for a plugin that is a single module; ``None`` if it cannot be found
    or holds no file (a zipped package). A file that cannot be read counts by its error, so a run
    never fails for it. Cached: the code does not change under a process."""
    try:
        spec = importlib.util.find_spec(package)
    except (ImportError, ValueError):
        return None
    if spec is None:
        return None
    locations = list(spec.submodule_search_locations or [])
    if len(locations) == 1:
        root = Path(locations[0])
        try:
            files = sorted(p for p in root.rglob("*") if p.is_file()
                           and "__pycache__" not in p.relative_to(root).parts and p.suffix != ".pyc")
        except (OSError, RuntimeError):  # a folder that cannot be listed, a symbolic-link loop
            return None
    elif not locations and spec.origin and Path(spec.origin).is_file():
        root, files = Path(spec.origin).parent, [Path(spec.origin)]
    else:  # a namespace package spread over folders, or a built-in module
        return None
    if not files:  # a zipped package, or an empty folder: nothing to fingerprint
        return None
    digest = hashlib.sha256()
    for path in files:
        digest.update(path.relative_to(root).as_posix().encode("utf-8", "surrogateescape") + b"\0")
        try:
            digest.update(hashlib.sha256(path.read_bytes()).digest())
        except OSError as exc:  # unreadable, or gone since the listing: named, not fatal
            digest.update(f"unreadable: {exc.errno}".encode())
    return digest.hexdigest()


def plugin_package(module: str) -> str:
    """The package holding an entry point's module (``musician_piano_hand.plugin`` ->
    ``musician_piano_hand``; ``acme.instruments.bell.plugin`` -> ``acme.instruments.bell``, not
    all of ``acme``), or the module itself for a plugin that is one module."""
    name = module.strip().split(":")[0]
    return name.rsplit(".", 1)[0] if "." in name else name


def code_fingerprints(plugin_module: str, backend_module: str | None = None) -> dict[str, str]:
    """``{package: sha256}`` of the core, the plugin's package (``plugin_module``: its entry
    point's module) and, if another, its backend's; packages that cannot be found are left
    out."""
    packages = [CORE_PACKAGE, plugin_package(plugin_module)]
    if backend_module:
        packages.append(plugin_package(backend_module))
    out: dict[str, str] = {}
    for package in dict.fromkeys(packages):
        fingerprint = package_fingerprint(package)
        if fingerprint is not None:
            out[package] = fingerprint
    return out


def code_differences(recorded: Any, now: Mapping[str, str]) -> list[str]:
    """The packages whose recorded fingerprint (a run's ``meta.json`` ``code``) differs from
    ``now``'s; a package recorded on one side only is not compared (an older run recorded none)."""
    if not isinstance(recorded, Mapping):
        return []
    return [name for name, sha in now.items() if name in recorded and recorded[name] != sha]
