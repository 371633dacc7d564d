site_name: mhi-mujoco
site_description: A MuJoCo testbed for mobile haptic interfaces
docs_dir: docs
# The reference generator and the page renderer are code, not pages; the study pages'
# templates (docs/templates/, rendered into docs/studies/ by docs/render_pages.py) are
# no pages either.
exclude_docs: |
  *.py
  /templates/
# Broken links and anchors fail the strict build.
validation:
  links:
    not_found: warn
    anchors: warn
theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy
plugins:
  - search
  - gen-files:
      scripts:
        - docs/gen_reference.py
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            # The code's docstrings document related parameters together ("a, b: ...").
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: true
            separate_signature: true
markdown_extensions:
  - admonition
  - tables
  - attr_list
  - toc:
      permalink: true
  - pymdownx.superfences
  # Code blocks that show a file of the repository (the example plug-ins) include it.
  - pymdownx.snippets:
      base_path: [.]
      check_paths: true
  - pymdownx.details
nav:
  - Home: index.md
  - Concepts:
      - The loop: concepts/loop.md
      - Timing and sensing: concepts/timing.md
      - Estimators: concepts/estimators.md
      - Rendering: concepts/rendering.md
      - Physics: concepts/physics.md
      - Units: concepts/units.md
  - Guides:
      - Compare estimators: guides/compare.md
      - Write a plug-in: guides/plugins.md
      - Sweeps and Ray: guides/sweeps.md
      - Experiments: guides/experiments.md
      - Environments and tours: guides/environments.md
      - Recordings: guides/recordings.md
      - Tests and CI: guides/development.md
  - Studies:
      - Studies: studies/index.md
      - "Table 2": studies/table2.md
      - Stability: studies/stability.md
      - Environments: studies/environments.md
      - Performance: studies/performance.md
      - Reliability: studies/reliability.md
  - Reference:
      - Scenario keys: reference/scenario.md
      - Command line: reference/cli.md
      - Components: reference/components.md
      - Output files: reference/outputs.md
      - Python API: reference/api.md
      - Layout: reference/layout.md
