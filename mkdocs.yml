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

extra_javascript:
  - javascripts/mathjax.js
  - https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: sphinx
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
      - A second site: results/second-site.md
      - Against other controllers: results/controllers.md
  - The controller: controller.md
  - The plant FMU: plant.md
  - Larger microgrids: microgrids.md
  - Adding a controller: extending.md
  - Runs and campaigns: runs.md
  - Data and forecasts: data.md
  - Benchmarks: benchmarks.md
  - Our readings of the paper: paper.md
  - Testing: testing.md
  - Architecture: architecture.md
  - Dependencies: dependencies.md
  - API reference: api.md
  - Changelog: changelog.md
