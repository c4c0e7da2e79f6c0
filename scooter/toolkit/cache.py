"""On-disk cache for derived expressions and generated code.

Entries are keyed by the content of what produced them (a SHA-256 of the
model definition plus the versions that matter), written atomically (a
temporary file in the same folder, then ``os.replace``), and rebuilt when they
cannot be read. The folder is ``$SCOOTER_CACHE_DIR`` when set, otherwise
``~/.cache/scooter``.

The folder is marked as scooter's by a file :data:`MARKER`, and every entry
has a name of scooter's (``KIND-<32 hex>.pkl``, ``numba-<24 hex>/``), so that
:func:`clear` removes only what the package wrote, and refuses a folder that
does not look like a scooter cache. A folder that cannot be used (a file in
its place, not creatable, read-only) is reported once, and the package runs
without caching.
"""
from __future__ import annotations

import errno
import hashlib
import os
import pickle
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

from . import atomic

__all__ = ["cache_dir", "content_key", "load", "store", "clear", "atomic_write_bytes", "mark",
           "is_own_entry", "ClearReport", "NotACacheError", "MARKER"]

FORMAT_VERSION = "1"
#: The file that marks a folder as a scooter cache.
MARKER = ".scooter-cache"
_MARKER_TEXT = "This folder is a cache of the scooter package; `python -m scooter cache clear`\n" \
               "removes what scooter wrote here and nothing else.\n"
_OWN_FILE = re.compile(r"^\.?[a-z][a-z0-9-]*-[0-9a-f]{32}\.pkl(\.tmp-[0-9a-f]{8}\.pkl)?$")
_OWN_DIR = re.compile(r"^numba-[0-9a-f]{24}$")
_WARNED: set = set()


def _warn_once(key, message) -> None:
    if key not in _WARNED:
        _WARNED.add(key)
        print(f"scooter: {message}", file=sys.stderr)


def _reason(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def cache_dir() -> Path:
    """The cache folder, created (and marked) on first use.

    A path that cannot be a folder (a file is there, it cannot be created) is
    reported once on standard error; the path is still returned and the
    package runs without caching.
    """
    root = os.environ.get("SCOOTER_CACHE_DIR")
    path = Path(root) if root else Path.home() / ".cache" / "scooter"
    if path.is_dir():
        return path
    if path.exists() or path.is_symlink():
        _warn_once((str(path), "unusable"), f"the cache folder {path} is a file, not a folder: "
                   "nothing will be cached (set SCOOTER_CACHE_DIR to a folder)")
        return path
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        _warn_once((str(path), "unusable"), f"cannot create the cache folder {path} "
                   f"({_reason(exc)}): nothing will be cached")
        return path
    mark(path)
    return path


def mark(root=None) -> None:
    """Write the marker file into the cache folder (if it can be written)."""
    root = Path(root) if root is not None else cache_dir()
    marker = root / MARKER
    if not marker.exists():
        try:
            atomic.write_text(marker, _MARKER_TEXT)
        except OSError:
            pass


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
    """The cached object, or ``None`` when missing; a corrupt entry is removed (with a message).

    So is a stale one: an entry whose pickle names a module or class that no
    longer exists (written before the package's modules moved), with a
    one-line message that says so.
    """
    path = _path(kind, key)
    if path.is_dir():
        _warn_once((str(path), "dir"), f"cache entry {path} is a folder, not a file: ignored "
                   "(scooter removes only files it wrote; remove it by hand)")
        return None
    if not path.exists():
        return None
    try:
        with open(path, "rb") as fh:
            stored_key, obj = pickle.load(fh)
        if stored_key != key:
            raise ValueError("key mismatch")
        return obj
    except (ImportError, AttributeError) as exc:
        # a pickle names its classes by module path: an entry written before a module moved
        # (or was renamed) is stale, not damaged; it is rebuilt like a corrupt one
        print(f"scooter: cache file {path} is stale, it refers to code that is no longer there "
              f"({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}); "
              "rebuilding it", file=sys.stderr)
    except Exception as exc:  # any unreadable file is rebuilt
        print(f"scooter: cache file {path} is corrupt ({type(exc).__name__}); rebuilding it",
              file=sys.stderr)
    try:
        path.unlink()
    except OSError:
        pass
    return None


def store(kind: str, key: str, obj):
    """Pickle ``obj`` under ``(kind, key)`` atomically; its path, or None if it cannot be written.

    A cache that cannot be written (read-only, a folder in the way, full) is
    reported once; the run goes on without caching.
    """
    path = _path(kind, key)
    try:
        if path.is_dir():
            raise IsADirectoryError(errno.EISDIR, "a folder is in the way", str(path))
        atomic.write_bytes(path, pickle.dumps((key, obj), protocol=pickle.HIGHEST_PROTOCOL))
    except OSError as exc:
        _warn_once((str(path.parent), "unusable"), f"cannot write to the cache folder "
                   f"{path.parent} ({_reason(exc)}): nothing will be cached")
        return None
    mark(path.parent)
    return path


# -- clearing ------------------------------------------------------------------------------
class NotACacheError(ValueError):
    """The folder does not look like a scooter cache (no marker, foreign entries)."""


@dataclass
class ClearReport:
    """What :func:`clear` did: entries removed, foreign entries kept, entries that resisted."""

    root: Path
    removed: list = field(default_factory=list)
    kept: list = field(default_factory=list)
    failed: list = field(default_factory=list)   # (name, reason)

    def __int__(self):
        return len(self.removed)

    def lines(self):
        """The report as text lines (what the command line prints)."""
        out = [f"removed {len(self.removed)} entries from {self.root}"]
        if self.kept:
            out.append(f"kept {len(self.kept)} entries scooter did not write: "
                       + ", ".join(sorted(self.kept)[:8]) + (" ..." if len(self.kept) > 8 else ""))
        for name, why in self.failed:
            out.append(f"could not remove {name}: {why}")
        return out


def is_own_entry(entry: Path) -> bool:
    """Whether a top-level entry of the cache folder is one scooter writes (by its name)."""
    if entry.name == MARKER:
        return entry.is_file()
    if _OWN_DIR.match(entry.name):
        return entry.is_dir() and not entry.is_symlink()
    return bool(_OWN_FILE.match(entry.name)) and entry.is_file()


def _own_in_module_folder(folder: Path, entry: Path) -> bool:
    """Files scooter (and numba, for scooter's module) write inside ``numba-<key>/``."""
    stem = "scooter_numba_" + folder.name[len("numba-"):]
    name = entry.name
    if entry.is_dir():
        return name == "__pycache__" and not entry.is_symlink()
    return (name.startswith(stem) or name.startswith("." + stem)
            or name == "compiled.sha256.json" or name.startswith(".compiled.sha256.json."))


def _remove_module_folder(folder: Path, report: ClearReport) -> bool:
    """Remove scooter's files in a module folder, then the folder if empty; True if gone."""
    stem = "scooter_numba_" + folder.name[len("numba-"):]
    for entry in sorted(folder.iterdir()):
        if not _own_in_module_folder(folder, entry):
            continue
        try:
            if entry.is_dir():
                for f in entry.iterdir():
                    if f.name.startswith(stem) and f.is_file():
                        f.unlink()
                entry.rmdir()
            else:
                entry.unlink()
        except OSError:
            pass
    try:
        folder.rmdir()
    except OSError as exc:
        left = [str(p.relative_to(folder)) for p in folder.rglob("*")]
        own = any(_own_in_module_folder(folder, folder / p.split("/")[0]) for p in left)
        if exc.errno == errno.ENOTEMPTY and not own:
            why = "holds files scooter did not write"
        else:
            why = _reason(exc)
        report.failed.append((folder.name, why + (f" ({len(left)} entries left)" if left else "")))
        return False
    return True


def clear(force: bool = False) -> ClearReport:
    """Remove the cache entries scooter wrote, and nothing else; a :class:`ClearReport`.

    Raises :class:`NotACacheError` for a folder without the marker that holds
    entries scooter did not write, unless ``force`` (even then only scooter's
    entries are removed). An entry that cannot be removed is reported in
    ``failed``, not counted as removed.
    """
    root = Path(os.environ.get("SCOOTER_CACHE_DIR") or Path.home() / ".cache" / "scooter")
    report = ClearReport(root=root)
    if not root.is_dir():
        if root.exists():
            raise NotACacheError(f"the cache path {root} is a file, not a folder")
        return report
    entries = sorted(root.iterdir())
    foreign = [e.name for e in entries if not is_own_entry(e)]
    if foreign and not (root / MARKER).is_file() and not force:
        raise NotACacheError(
            f"{root} does not look like a scooter cache (no {MARKER} marker, and it holds "
            f"{', '.join(foreign[:3])}{' ...' if len(foreign) > 3 else ''}); nothing removed "
            "(--force removes only scooter's own entries from it)")
    report.kept = foreign
    for entry in entries:
        if entry.name in foreign or entry.name == MARKER:
            continue
        if entry.is_dir():
            if _remove_module_folder(entry, report):
                report.removed.append(entry.name)
            continue
        try:
            entry.unlink()
        except OSError as exc:
            report.failed.append((entry.name, _reason(exc)))
        else:
            report.removed.append(entry.name)
    marker = root / MARKER
    if marker.is_file() and not report.kept and not report.failed:
        try:
            marker.unlink()
        except OSError:
            pass
    return report
