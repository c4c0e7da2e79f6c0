"""On-disk cache for derived expressions and generated code.

Entries are keyed by the content of what produced them (a SHA-256 of the
model definition plus the versions that matter), written atomically (a
temporary file in the same folder, then ``os.replace``), and rebuilt when they
cannot be read. The folder is ``$SCOOTER_CACHE_DIR`` when set, otherwise
``~/.cache/scooter``.
"""
from __future__ import annotations

import hashlib
import os
import pickle
import shutil
import sys
import tempfile
from pathlib import Path

from . import atomic

__all__ = ["cache_dir", "content_key", "load", "store", "clear", "atomic_write_bytes"]

FORMAT_VERSION = "1"


def cache_dir() -> Path:
    """The cache folder, created on first use."""
    root = os.environ.get("SCOOTER_CACHE_DIR")
    path = Path(root) if root else Path.home() / ".cache" / "scooter"
    path.mkdir(parents=True, exist_ok=True)
    return path


def content_key(*parts) -> str:
    """SHA-256 hex digest of the string forms of ``parts`` and the format version."""
    h = hashlib.sha256(FORMAT_VERSION.encode())
    for part in parts:
        h.update(b"\0")
        h.update(str(part).encode())
    return h.hexdigest()


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` so that readers see the old file or the new one, never half."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic.write_bytes(path, data)


def _path(kind: str, key: str) -> Path:
    return cache_dir() / f"{kind}-{key[:32]}.pkl"


def load(kind: str, key: str):
    """The cached object, or ``None`` when missing; a corrupt entry is removed (with a message)."""
    path = _path(kind, key)
    if not path.exists():
        return None
    try:
        with open(path, "rb") as fh:
            stored_key, obj = pickle.load(fh)
        if stored_key != key:
            raise ValueError("key mismatch")
        return obj
    except Exception as exc:  # any unreadable file is rebuilt
        print(f"scooter: cache file {path} is corrupt ({type(exc).__name__}); rebuilding it",
              file=sys.stderr)
        try:
            path.unlink()
        except OSError:
            pass
        return None


def store(kind: str, key: str, obj) -> Path:
    """Pickle ``obj`` under ``(kind, key)`` atomically; returns the file's path."""
    path = _path(kind, key)
    atomic_write_bytes(path, pickle.dumps((key, obj), protocol=pickle.HIGHEST_PROTOCOL))
    return path


def clear() -> int:
    """Remove every cache entry; returns how many files and folders were removed."""
    root = cache_dir()
    n = 0
    for entry in root.iterdir():
        if entry.is_dir():
            shutil.rmtree(entry, ignore_errors=True)
        else:
            entry.unlink(missing_ok=True)
        n += 1
    return n
