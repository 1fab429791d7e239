"""Fingerprints of the code a run was made with.

A run's ``meta.json`` records the package versions (:func:`musician.runner.versions`), but a
plugin's version does not change with every edit, so two runs of "0.1.0" may come from different
code. :func:`code_fingerprints` gives the SHA-256 of every file of the core package, the plugin's
package and its backend's package (sources and data, not ``__pycache__``): ``meta.json`` keeps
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
    top-level ``package`` (``__pycache__`` and ``*.pyc`` left out), in sorted order, or of the
    module's one file for a plugin that is a single module; ``None`` if it cannot be found.
    Cached: the code does not change under a process."""
    try:
        spec = importlib.util.find_spec(package)
    except (ImportError, ValueError):
        return None
    if spec is None:
        return None
    locations = list(spec.submodule_search_locations or [])
    if len(locations) == 1:
        root = Path(locations[0])
        files = sorted(p for p in root.rglob("*") if p.is_file()
                       and "__pycache__" not in p.relative_to(root).parts and p.suffix != ".pyc")
    elif not locations and spec.origin and Path(spec.origin).is_file():
        root, files = Path(spec.origin).parent, [Path(spec.origin)]
    else:  # a namespace package spread over folders, or a built-in module
        return None
    digest = hashlib.sha256()
    for path in files:
        digest.update(path.relative_to(root).as_posix().encode() + b"\0")
        digest.update(hashlib.sha256(path.read_bytes()).digest())
    return digest.hexdigest()


def top_package(module: str) -> str:
    """The top-level package of a dotted module name (``musician_piano_hand.plugin`` ->
    ``musician_piano_hand``)."""
    return module.strip().split(":")[0].split(".")[0]


def code_fingerprints(plugin_module: str, backend_module: str | None = None) -> dict[str, str]:
    """``{package: sha256}`` of the core, the plugin's package (``plugin_module``: its entry
    point's module) and, if another, its backend's; packages that cannot be found are left
    out."""
    packages = [CORE_PACKAGE, top_package(plugin_module)]
    if backend_module:
        packages.append(top_package(backend_module))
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
