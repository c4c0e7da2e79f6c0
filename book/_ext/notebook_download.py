"""Offer every notebook page of the book as a ``.ipynb`` download.

sphinx-book-theme shows a ``.ipynb`` entry in its download menu when the page
context has ``ipynb_source`` (a path below ``_sources``), but only its launch
buttons set it. This extension sets it for every page that is a notebook (a
MyST Markdown file with a ``kernelspec`` in its front matter) and writes the
notebook, converted from the MyST source by jupytext, to
``_build/html/_sources/<page>.ipynb``. The notebook carries no outputs: it is
the chapter as a reader runs it, top to bottom, in a fresh kernel where the
``scooter`` package is installed (``pip install .``, see README).

The files are written when the build has finished, after the theme's own
launch-button code (which, once launch buttons are switched on, copies the
executed notebook to the same place), so the download is always the clean
conversion of the source.
"""

import os

#: Attribute of the Sphinx app holding the notebook pages written: docname -> source path.
_NOTEBOOKS = "_scooter_notebook_pages"


def _is_notebook(app, pagename):
    metadata = app.env.metadata.get(pagename, {})
    return "kernelspec" in metadata


def set_ipynb_source(app, pagename, templatename, context, doctree):
    """Point the theme's download menu at ``_sources/<page>.ipynb``."""
    if doctree is None or not _is_notebook(app, pagename):
        return
    context["ipynb_source"] = pagename + ".ipynb"
    getattr(app, _NOTEBOOKS)[pagename] = str(app.env.doc2path(pagename))


def notebook_from_source(path):
    """The notebook (nbformat 4, no outputs) that jupytext reads from a MyST file."""
    import jupytext

    nb = jupytext.read(path)
    nb.metadata.pop("jupytext", None)      # a plain notebook, not paired to a text file
    nb.metadata.setdefault("language_info", {"name": "python"})
    return nb


def write_notebooks(app, exc):
    """Write one ``.ipynb`` per notebook page into ``<outdir>/_sources``."""
    if exc is not None or app.builder.format != "html":
        return
    import nbformat

    for pagename, source in sorted(getattr(app, _NOTEBOOKS, {}).items()):
        target = os.path.join(app.outdir, "_sources", pagename + ".ipynb")
        os.makedirs(os.path.dirname(target), exist_ok=True)
        tmp = target + ".tmp"
        nbformat.write(notebook_from_source(source), tmp)
        os.replace(tmp, target)


def setup(app):
    setattr(app, _NOTEBOOKS, {})
    # Before the theme's add_header_buttons (priority 501), which reads ipynb_source.
    app.connect("html-page-context", set_ipynb_source, priority=400)
    app.connect("build-finished", write_notebooks)
    return {"parallel_read_safe": True, "parallel_write_safe": False}
