site_name: brdffit
site_description: Fit reflectance models to measured goniometric data, in JAX
repo_name: brdffit
docs_dir: docs
strict: true
exclude_docs: |
  hooks.py
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    - scheme: default
      primary: blue grey
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
hooks:
  - docs/hooks.py
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: null
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2
            show_attribute_values: false
nav:
  - Home: index.md
  - User guide:
      - Data and formats: guide/data.md
      - Models and presets: guide/models.md
      - The verdicts and the scene: guide/verdicts.md
      - Uncertainty: guide/uncertainty.md
      - Colour and spectra: guide/colour.md
      - Real measurements: guide/real-data.md
      - Export to renderers: guide/export.md
      - Scaling out: guide/scaling.md
      - Stability and limitations: guide/stability.md
      - Performance: performance.md
  - Reference:
      - Python API: reference/api.md
      - Command line: reference/cli.md
      - Conventions: conventions.md
      - Architecture: architecture.md
  - Changelog: changelog.md
