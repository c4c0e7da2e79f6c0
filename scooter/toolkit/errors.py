"""Bad input, said in one line (lowest layer: every layer may raise it).

:class:`UsageError` is what the command line turns into ``error: ...`` and exit
status 2; :func:`check_outputs` refuses an output path before any work.
"""
from __future__ import annotations

from .atomic import check_output_path

__all__ = ["UsageError", "check_outputs"]


class UsageError(Exception):
    """Bad input on the command line (exit status 2)."""


def check_outputs(**options):
    """Check output paths before any work: ``check_outputs(output=(path, suffixes), ...)``.

    Each keyword is an option name (``plot`` for ``--plot``) with its path (None:
    not given) and allowed extensions; the first bad one raises :class:`UsageError`.
    """
    for name, (path, suffixes) in options.items():
        if path is not None:
            try:
                check_output_path(path, "--" + name.replace("_", "-"), suffixes)
            except ValueError as exc:
                raise UsageError(str(exc)) from None
