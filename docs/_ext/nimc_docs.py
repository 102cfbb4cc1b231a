"""Local Sphinx helpers of the nimc_toolbox docs (no network, no state).

* :class:`ExampleOrder`: the gallery's order of the examples (first steps first).
* Module constants re-exported by a package (``nimc_toolbox.fuzzy.MAX_FIT_BYTES``) get
  the docstring written under their assignment in the module that defines them;
  autodoc only reads the attribute docstrings of the module it is pointed at.
* Bars around a term (``|d|``, ``|det df/du|``) are the package's notation for absolute
  values and determinants; in reStructuredText they are substitution references. They
  are escaped in the docstrings autodoc reads (outside inline literals and roles).
* ``.. nimc-face:: PACKAGE``: a nested package's public face, from its ``__all__``.
* ``.. nimc-help:: [COMMAND]``: the ``--help`` text of the ``nimc`` command line, made
  from the parser itself at build time.
* Autosummary's one-line summaries do not end at "Fig." or "Figs." (the docstrings
  cite "Fig. 3.6" in their first sentence).
* After the gallery is generated, every example must have drawn at least one figure
  (a warning otherwise, so ``-W`` fails the build): the gallery shows each example's
  own figures, none stored.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import io
import os
import re
import sys
from pathlib import Path

from docutils import nodes
from sphinx.ext import autosummary
from sphinx.pycode import ModuleAnalyzer
from sphinx.util import logging
from sphinx.util.docutils import SphinxDirective

logger = logging.getLogger(__name__)

ORDER = (
    "filter_design",
    "fbf_identification",
    "user_plant",
    "nimc_exact_inverse",
    "walkthrough_own_plant",
    "compare_own_plants",
    "new_user_plants",
    "adaptive_tables",
    "nmpc_vs_nimc",
    "sweep_inverted_pendulum",
)
"""Gallery order (file stems); examples not listed come last, by name."""


class ExampleOrder:
    """Sort key of sphinx-gallery's ``within_subsection_order``.

    Parameters
    ----------
    src_dir : str
        The gallery's source folder (unused, sphinx-gallery passes it).
    """

    def __init__(self, src_dir: str) -> None:
        self.src_dir = src_dir

    def __repr__(self) -> str:
        return "<ExampleOrder>"

    def __call__(self, filename: str) -> tuple[int, str]:
        """The rank of ``filename`` in :data:`ORDER`."""
        stem = Path(filename).stem
        return (ORDER.index(stem) if stem in ORDER else len(ORDER), stem)


def _defining_docstring(fullname: str, obj: object) -> list[str]:
    """The attribute docstring of ``fullname``'s value in the module that assigns it."""
    package, _, attr = fullname.rpartition(".")
    for modname, module in sorted(sys.modules.items()):
        if not modname.startswith(package.split(".")[0] + ".") or module is None:
            continue
        if getattr(module, attr, None) is not obj:
            continue
        try:
            docs = ModuleAnalyzer.for_module(modname).find_attr_docs()
        except Exception:  # no source, e.g. a C module
            continue
        if ("", attr) in docs:
            return list(docs[("", attr)])
    return []


def _constant_docstrings(app, what, name, obj, options, lines) -> None:
    if what != "data":
        return
    found = _defining_docstring(name, obj)
    if found:
        lines[:] = found
    elif "\n".join(lines).strip() == (type(obj).__doc__ or "").strip():
        lines[:] = []  # not float's or dict's docstring for a constant without its own


_CODE = re.compile(r"(``.+?``|`[^`]+`)")
"""Inline literals and interpreted text (roles, math): left as they are."""
_BARS = re.compile(r"(?<![\\\w|])\|(?=[^\s|])([^|`\n]*?[^\s|\\])\|(?![\w|])")
"""``|x|`` as reStructuredText would read a substitution reference."""


def escape_bars(line: str) -> str:
    r"""``line`` with every ``|x|`` outside inline literals escaped to ``\|x\|``."""
    parts = _CODE.split(line)
    for i in range(0, len(parts), 2):
        parts[i] = _BARS.sub(r"\\|\1\\|", parts[i])
    return "".join(parts)


def _escape_docstring_bars(app, what, name, obj, options, lines) -> None:
    lines[:] = [escape_bars(line) for line in lines]


class NimcHelp(SphinxDirective):
    """``.. nimc-help:: [COMMAND]``: the ``nimc [COMMAND] --help`` text."""

    optional_arguments = 1

    def run(self) -> list[nodes.Node]:
        """A literal block with the help text."""
        from nimc_toolbox.cli import build_parser

        parser = build_parser()
        if self.arguments:
            (sub,) = (a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
            parser = sub.choices[self.arguments[0]]
        out = io.StringIO()
        columns = os.environ.get("COLUMNS")
        os.environ["COLUMNS"] = "88"  # argparse wraps to the terminal: fix the width
        try:
            with contextlib.redirect_stdout(out):
                parser.print_help()
        finally:
            if columns is None:
                del os.environ["COLUMNS"]
            else:
                os.environ["COLUMNS"] = columns
        text = out.getvalue().rstrip()
        return [nodes.literal_block(text, text, language="text")]


def check_gallery_figures(app) -> None:
    """Warn for every example of the gallery that drew no figure in this build."""
    conf = app.config.sphinx_gallery_conf
    if str(conf.get("plot_gallery", "True")).lower() in ("false", "0"):
        return  # examples not executed (-D plot_gallery=0)
    examples = Path(conf["examples_dirs"])
    gallery = Path(app.srcdir) / conf["gallery_dirs"]
    for script in sorted(examples.glob("*.py")):
        if not re.search(conf["filename_pattern"], str(script)):
            continue
        page = gallery / f"{script.stem}.rst"  # rewritten whenever the example reruns
        text = page.read_text(encoding="utf-8") if page.exists() else ""
        if f"images/sphx_glr_{script.stem}_001.png" not in text:
            logger.warning(
                "example %s drew no figure: the gallery shows each example's own figures",
                script.name,
            )


class NimcFace(SphinxDirective):
    """``.. nimc-face:: PACKAGE``: a subpackage's public face, written from its ``__all__``.

    The package's docstring (``automodule``), then every name of its ``__all__``: a link
    to the parent package's page where the parent re-exports the same object, an
    ``auto*`` entry of its own otherwise. A name added to ``__all__`` is on the page with
    no edit here.
    """

    required_arguments = 1

    def run(self) -> list[nodes.Node]:
        """Insert the generated reStructuredText where the directive stands."""
        name = self.arguments[0]
        module = importlib.import_module(name)
        parent = importlib.import_module(name.rsplit(".", 1)[0])
        lines = [f".. automodule:: {name}", "   :no-members:", "", f".. currentmodule:: {name}", ""]
        linked, own = [], []
        for attr in module.__all__:
            obj = getattr(module, attr)
            if getattr(parent, attr, None) is obj:
                role = "class" if isinstance(obj, type) else "func" if callable(obj) else "data"
                linked.append(f":{role}:`{attr} <{parent.__name__}.{attr}>`")
            else:
                kind = "class" if isinstance(obj, type) else "function" if callable(obj) else "data"
                own.append(f".. auto{kind}:: {attr}")
        if linked:
            lines += ["Re-exported by the parent: " + ", ".join(linked) + ".", ""]
        for entry in own:
            lines += [entry, ""]
        self.state_machine.insert_input(lines, self.get_source_info()[0])
        return []


def setup(app):
    """Register the hooks and the directives."""
    extra = ("Fig.", "Figs.")  # a summary sentence does not end there
    autosummary.WELL_KNOWN_ABBREVIATIONS = (*autosummary.WELL_KNOWN_ABBREVIATIONS, *extra)
    app.connect("autodoc-process-docstring", _constant_docstrings, priority=400)
    app.connect("autodoc-process-docstring", _escape_docstring_bars, priority=600)
    app.add_directive("nimc-help", NimcHelp)
    app.add_directive("nimc-face", NimcFace)
    app.connect("builder-inited", check_gallery_figures, priority=900)  # after the gallery
    return {"parallel_read_safe": True, "parallel_write_safe": True}
