"""How a report points at its images and audio: relative URLs, or data URIs with ``--embed``."""

from __future__ import annotations

import base64
import logging
import mimetypes
import os
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import quote

log = logging.getLogger(__name__)

MIME_TYPES = {".png": "image/png", ".wav": "audio/wav", ".flac": "audio/flac",
              ".html": "text/html", ".svg": "image/svg+xml"}


@dataclass(frozen=True)
class Linker:
    """URLs of files as seen from the page written into ``page_dir``."""

    page_dir: Path
    embed: bool = False

    def url(self, path: Path) -> str:
        """A data URI of ``path`` when embedding media, else its relative, percent-quoted URL;
        a file that cannot be read for embedding is linked instead, with a warning."""
        path = Path(path)
        if self.embed and path.suffix.lower() in (".png", ".wav", ".flac"):
            try:
                return data_uri(path)
            except OSError as exc:
                log.warning("%s could not be embedded in the report (linked instead): %s",
                            path, exc)
        return self.href(path)

    def href(self, path: Path) -> str:
        """The relative, percent-quoted URL of ``path`` (never inlined: for links to pages)."""
        rel = os.path.relpath(_resolved(Path(path)), _resolved(Path(self.page_dir)))
        return quote(os.fsencode(Path(rel).as_posix()))  # the name's bytes, UTF-8 or not


def _resolved(path: Path) -> Path:
    """``path`` with its links resolved; its absolute path when they cannot be (a link loop)."""
    try:
        return path.resolve()
    except (OSError, RuntimeError):
        return path.absolute()


def lies_outside(path: Path, folder: Path) -> bool:
    """True if ``path``, its links resolved, lies outside ``folder`` (a link in a run's plots/
    to ``/etc/passwd``: a page must neither show nor inline such a file); also for a link that
    cannot be resolved (a loop)."""
    try:
        return not Path(path).resolve(strict=True).is_relative_to(Path(folder).resolve())
    except (OSError, RuntimeError):
        return True


def printable_name(path: Path) -> str:
    """``path`` as a warning can show it: a name that is not UTF-8 with its odd bytes escaped
    (``bad\\xff.png``)."""
    return os.fsencode(str(path)).decode("utf-8", "backslashreplace")


def data_uri(path: Path) -> str:
    """``data:<mime>;base64,...`` of a file."""
    mime = MIME_TYPES.get(path.suffix.lower()) or mimetypes.guess_type(path.name)[0] \
        or "application/octet-stream"
    return f"data:{mime};base64,{base64.b64encode(path.read_bytes()).decode('ascii')}"
