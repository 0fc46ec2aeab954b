# Sphinx configuration of the emden user manual (built by `make docs` into build/docs).
project = "emden"
author = "the emden developers"
copyright = "the emden developers"

extensions = ["myst_parser"]
source_suffix = {".md": "markdown"}
root_doc = "index"
exclude_patterns = []

# Headings up to ### get anchors, so that pages can link to sections: [text](running.md#restarts).
myst_heading_anchors = 3
myst_enable_extensions = []

html_theme = "furo"
html_title = "emden"
html_static_path = []
pygments_style = "sphinx"
