"""C source compiled at first use with the machine's C compiler into a cached shared library.

The NMPC's RTI step (:mod:`flie_bt.control.nmpc_codegen`) and the depth filter's kernel
(:mod:`flie_bt.perception.cloud`) are plain C loaded with ctypes; no package needs a build step or a
wheel per platform. The compiler is ``$FLIE_BT_CC`` (default ``cc``). Libraries live in
``$FLIE_BT_CACHE_DIR`` (default ``$XDG_CACHE_HOME/flie_bt/native`` or ``~/.cache/flie_bt/native``),
named by a hash of the source, the compiler command, the flags and whatever else the caller keys on
(e.g. the path of a library it links), so a cached library is never stale. Each is compiled to a
temporary file and renamed into place (atomic on POSIX): parallel processes compiling one key at once
each load a whole library. :func:`build` raises :class:`BuildError` when no compiler works; each caller
keeps its own slower path and says so once (:class:`Fallback`).
"""

from __future__ import annotations

import hashlib
import logging
import os
import shlex
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path

__all__ = ["BuildError", "Fallback", "build", "cache_dir", "compiler", "library_path"]


class BuildError(RuntimeError):
    """No compiler, or the compiler failed (the message says which, with its stderr)."""


def cache_dir() -> Path:
    """Where compiled libraries live: $FLIE_BT_CACHE_DIR, else the user's cache dir."""
    if env := os.environ.get("FLIE_BT_CACHE_DIR"):
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "flie_bt" / "native"


def compiler() -> list[str]:
    """The C compiler command ($FLIE_BT_CC, e.g. ``gcc`` or ``clang``; default ``cc``)."""
    return shlex.split(os.environ.get("FLIE_BT_CC", "cc"))


def library_path(src: str, prefix: str, flags: Sequence[str], key: Sequence[str] = ()) -> Path:
    """The cache entry for this source, the compiler command, ``flags`` and the caller's ``key``."""
    parts = [src, *compiler(), *flags, *key]
    digest = hashlib.sha256("\0".join(parts).encode()).hexdigest()[:20]
    return cache_dir() / f"{prefix}_{digest}.so"


def _compile(src: str, cmd: list[str], flags: Sequence[str], target: Path) -> None:
    """Compile into a temporary file next to ``target`` and rename it into place."""
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=target.stem + ".", suffix=".tmp", dir=target.parent)
    os.close(fd)
    c_file = tmp + ".c"
    try:
        Path(c_file).write_text(src)
        # Sources before libraries: a static linker resolves left to right.
        head = [f for f in flags if not f.startswith(("-l", "-L", "-Wl,"))]
        tail = [f for f in flags if f.startswith(("-l", "-L", "-Wl,"))]
        subprocess.run([*cmd, *head, "-o", tmp, c_file, *tail], check=True, capture_output=True, text=True)
        os.replace(tmp, target)
    finally:
        for leftover in (tmp, c_file):
            if os.path.exists(leftover):
                os.unlink(leftover)


def build(src: str, prefix: str, flags: Sequence[str], key: Sequence[str] = ()) -> Path:
    """The shared library compiled from ``src`` with ``flags`` (``-shared -fPIC`` included by the
    caller), compiling it on a cache miss. Raises :class:`BuildError` when that is impossible."""
    target = library_path(src, prefix, flags, key)
    if target.exists():
        return target
    cmd = compiler()
    if shutil.which(cmd[0]) is None:
        raise BuildError(f"no C compiler {cmd[0]!r} (set FLIE_BT_CC)")
    try:
        _compile(src, cmd, flags, target)
    except (OSError, subprocess.CalledProcessError) as exc:
        raise BuildError(f"compiling failed: {getattr(exc, 'stderr', '') or exc}") from exc
    return target


class Fallback:
    """One warning per process that ``what`` runs without its compiled library, and why."""

    def __init__(self, logger: logging.Logger, what: str) -> None:
        self.logger, self.what = logger, what
        self.warned = False

    def warn(self, problem: str) -> None:
        if not self.warned:
            self.logger.warning("%s; %s", problem, self.what)
            self.warned = True
