"""Offer every notebook page of the book as a ``.ipynb`` download; switch launch buttons on.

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

#: The hubs of the launch buttons, used once ``repository.url`` is set in _config.yml.
LAUNCH_HUBS = {
    "binderhub_url": "https://mybinder.org",
    "colab_url": "https://colab.research.google.com",
    "notebook_interface": "jupyterlab",
}
#: The repository Jupyter Book falls back to when none is configured (not this book's).
_JB_DEFAULT_REPOSITORY = "executablebooks/jupyter-book"


def switch_launch_buttons(app, config):
    """Launch buttons on exactly when the book's repository URL is set.

    With a repository, empty hub entries of ``launch_buttons`` get :data:`LAUNCH_HUBS`;
    without one (or with Jupyter Book's fallback URL), every hub is cleared, so no page
    links a notebook in somebody else's repository.
    """
    opts = config.html_theme_options
    url = opts.get("repository_url") or ""
    buttons = dict(opts.get("launch_buttons") or {})
    if url and _JB_DEFAULT_REPOSITORY not in url:
        for key, value in LAUNCH_HUBS.items():
            if not buttons.get(key):
                buttons[key] = value
    else:
        for key in ("binderhub_url", "jupyterhub_url", "colab_url", "deepnote_url",
                    "jupyterlite_url"):
            buttons[key] = ""
        buttons["thebe"] = False
    opts["launch_buttons"] = buttons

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
    app.connect("config-inited", switch_launch_buttons)
    # Before the theme's add_header_buttons (priority 501), which reads ipynb_source.
    app.connect("html-page-context", set_ipynb_source, priority=400)
    app.connect("build-finished", write_notebooks)
    return {"parallel_read_safe": True, "parallel_write_safe": False}
