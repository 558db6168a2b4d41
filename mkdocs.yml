site_name: droopmpc
site_description: Robust minmax MPC with adaptive droop gains for a standalone microgrid, co-simulated against an FMI 2.0 plant
docs_dir: docs
site_dir: build/site
strict: true
# included into the pages by pymdownx.snippets, not pages of their own
exclude_docs: |
  generated/

theme:
  name: material
  # the system's fonts: no request to a font host, so a page is whole offline
  font: false
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.suggest

hooks:
  - scripts/docs_hooks.py

markdown_extensions:
  - admonition
  - attr_list
  - footnotes
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

# tighter table cells, and a shadow on a table that scrolls (docs/stylesheets/tables.css)
extra_css:
  - stylesheets/tables.css

# MathJax from the site itself (scripts/docs_hooks.py copies it in from the
# django-static-mathjax package), so the maths renders offline
extra_javascript:
  - javascripts/mathjax.js
  - javascripts/mathjax/tex-chtml.js

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: ["."]
          options:
            # the code's docstrings: NumPy sections, Sphinx roles in the text
            # (scripts/griffe_roles.py makes those links or code)
            docstring_style: numpy
            extensions:
              - scripts/griffe_roles.py:SphinxRoles
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Configuration: configuration.md
  - Results:
      - The 48-h study: results/study.md
      - Synchronized motion: results/validation.md
      - At the level of the inverters: results/detailed.md
      - Across a year: results/year.md
      - Ramped updates: results/ramps.md
      - Four units: results/four-units.md
      - A diesel set: results/diesel.md
      - A second site: results/second-site.md
      - Against other controllers: results/controllers.md
  - The controller: controller.md
  - The plant FMU: plant.md
  - Larger microgrids: microgrids.md
  - Adding a controller: extending.md
  - Adding a plant: extending-plants.md
  - Adding a unit role: extending-roles.md
  - Runs and campaigns: runs.md
  - On a bench: bench.md
  - Data and forecasts: data.md
  - Benchmarks: benchmarks.md
  - Our readings of the paper: paper.md
  - Testing: testing.md
  - Architecture: architecture.md
  - Dependencies: dependencies.md
  - API reference: api.md
  - Changelog: changelog.md
