# The documentation site: pip install -e '.[docs]' && mkdocs serve  (or: mkdocs build --strict)
site_name: jaxgait
site_description: >-
  Fast, differentiable, batched analysis of passive bipedal running and walking
  (McGeer 1988, 1989) in JAX
docs_dir: docs
# the hook module lives in docs/ beside the pages it generates; it is not a page
exclude_docs: |
  _hooks.py
hooks:
  - docs/_hooks.py
# with --strict every broken link, missing anchor or unrecognised link fails the build
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

theme:
  name: material
  # system fonts: the site loads nothing from outside itself (no Google Fonts), so it reads
  # the same offline and the browser check (tests/test_browser.py) sees no failed request
  font: false
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - User guide:
      - Running (McGeer 1989): guide/running.md
      - Walking (McGeer 1988): guide/walking.md
      - The gait layer and your own model: guide/gait-layer.md
      - Continuation and root loci: guide/continuation.md
      - Sweeps: guide/sweeps.md
      - Surveys of cycles: guide/survey.md
      - Design by gradient: guide/design.md
      - Identification: guide/identification.md
      - Control: guide/control.md
      - The hybrid layer: guide/hybrid.md
      - Statuses: guide/statuses.md
      - The command line: guide/cli.md
  - Notebooks:
      - Gallery (every figure of both papers): gallery.md
      - Root loci: notebooks/root_loci.ipynb
      - Walking: notebooks/walking.ipynb
      - Running parameter studies: notebooks/running_parameters.ipynb
      - Walking, the remaining figures: notebooks/walking_gallery.ipynb
      - Friction: notebooks/friction.ipynb
      - Transients: notebooks/transients.ipynb
      - Design: notebooks/design.ipynb
      - Identifying figure 2: notebooks/identify_figure2.ipynb
      - Live exploration: notebooks/explore.ipynb
  - Reference:
      - CLI reference: reference/cli.md
      - Status codes: reference/statuses.md
      - API:
          - jaxgait: api/jaxgait.md
          - jaxgait.running: api/running.md
          - jaxgait.walking: api/walking.md
          - jaxgait.gait: api/gait.md
          - jaxgait.hybrid: api/hybrid.md
          - jaxgait.sweep: api/sweep.md
          - jaxgait.design: api/design.md
          - jaxgait.control: api/control.md
          - jaxgait.plotting: api/plotting.md
          - jaxgait.models: api/models.md
          - jaxgait.slip: api/slip.md
          - continuation: api/continuation.md
  - How it works: how-it-works.md
  - Performance: performance.md
  - Changelog: changelog.md

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.superfences
  - pymdownx.snippets:
      # --8<-- "CHANGELOG.md": paths from the repository root (mkdocs runs there)
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - mkdocs-jupyter:
      # the test suite executes the notebooks (nbmake); the site shows them as stored
      execute: false
      include: ["*.ipynb"]
      ignore_h1_titles: true
      # no cache folder in the checkout (converting stored notebooks is quick)
      cache: false
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: ["."]
          options:
            # static analysis only (griffe reads the source): building the site never
            # imports or runs jaxgait's numerics
            allow_inspection: false
            # the docstrings are Markdown (**Arguments:** / **Returns:** lists)
            docstring_style: null
            show_root_heading: true
            show_root_full_path: true
            show_source: false
            show_signature_annotations: false
            separate_signature: true
            members_order: source
            heading_level: 2
            show_bases: true
            merge_init_into_class: true
