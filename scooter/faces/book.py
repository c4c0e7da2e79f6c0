"""Helpers for the book's notebooks (book chapters 1 to 10).

:func:`glue` hands a number computed on a page to the page's text when the
book is built, so that prose and output cannot drift apart: a cell computes
``glue("total_mass", params.total_mass)`` and the text writes
``{glue:text}`total_mass:.2f```. It uses myst-nb's ``glue`` when myst-nb is
installed (the book build) and only returns the value otherwise, so a chapter
downloaded as a notebook runs wherever the ``scooter`` package is installed.

>>> from scooter.faces.book import glue
>>> float(glue("answer", 42.0))
42.0
"""

__all__ = ["glue"]


def glue(name, value):
    """Store ``value`` under ``name`` for the page text, without displaying it.

    Parameters
    ----------
    name : str
        The key the text refers to, ``{glue:text}`name:FORMAT```.
    value : float, int or str
        The computed value (a plain Python number: numpy scalars are converted).

    Returns
    -------
    The value, so that a cell can glue and use it in one line.
    """
    if hasattr(value, "item"):          # numpy scalar -> Python number
        value = value.item()
    try:
        from myst_nb import glue as _myst_glue
    except ImportError:                 # outside the book build: nothing to store
        return value
    _myst_glue(name, value, display=False)
    return value
