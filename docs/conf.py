"""Sphinx configuration of crater_infer's documentation (built by ``bash .ci/docs``)."""

import sys
from pathlib import Path

import crater_infer

sys.path.insert(0, str(Path(__file__).parent / "_ext"))

import package_names

package_names.write(Path(__file__).parent / "api" / "top.md")  # the package's names, generated

project = "crater_infer"
author = "the crater_infer developers"
copyright = "2026, the crater_infer developers"
release = version = crater_infer.__version__

extensions = [
    "myst_nb",  # Markdown pages (MyST) and the notebooks, rendered with their outputs
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.viewcode",
    "command_help",  # every command's --help, read from the parser
]
source_suffix = {".md": "myst-nb", ".ipynb": "myst-nb"}
exclude_patterns = ["_build", "README.md"]
myst_enable_extensions = ["colon_fence", "dollarmath"]
myst_heading_anchors = 3

# the notebooks are run by docs/run_notebooks.py (in notebooks/, where they read the
# bundled campaigns) before Sphinx; Sphinx renders what they printed and drew
nb_execution_mode = "off"
nb_merge_streams = True

autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_default_options: dict = {}  # each directive names its members
napoleon_numpy_docstring = True

html_theme = "pydata_sphinx_theme"
html_title = f"crater_infer {release}"
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc"],
}
html_show_sourcelink = False
html_sidebars = {"**": []}  # the top bar navigates; the page's own sections are at its right
