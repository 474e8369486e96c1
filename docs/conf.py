"""Sphinx configuration: `make docs` builds docs/_build/html with warnings as errors."""
import os
import sys

sys.path.insert(0, os.path.abspath('..'))
sys.path.insert(0, os.path.abspath('_ext'))
from friction_osc_ros import __version__  # noqa: E402

project = 'friction_osc_ros'
author = 'friction_osc_ros maintainers'
copyright = '2026, friction_osc_ros maintainers'
version = release = __version__

extensions = [
    'sphinx.ext.autodoc',
    'sphinx.ext.mathjax',
    'sphinx.ext.viewcode',
    'numpydoc',
    'myst_parser',
    'interface_tables',
]
source_suffix = {'.rst': 'restructuredtext', '.md': 'markdown'}
exclude_patterns = ['_build', 'figures/*.npz', '_generated']
myst_heading_anchors = 3
myst_enable_extensions = ['dollarmath']
# numpydoc renders the sections; members are listed by autodoc, not by numpydoc's autosummary.
numpydoc_show_class_members = False
numpydoc_xref_param_type = False
autodoc_member_order = 'bysource'
autodoc_typehints = 'none'  # the numpydoc Parameters sections carry the types and units
html_theme = 'pydata_sphinx_theme'
html_title = f'friction_osc_ros {version}'
html_theme_options = {'navigation_depth': 3, 'show_toc_level': 2}
# The README and docs/model.md hold the figures (docs/figures/*.png, made by `make figures`).
suppress_warnings = ['myst.xref_missing']
