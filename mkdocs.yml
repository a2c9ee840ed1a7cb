site_name: amot_mj
site_description: Active multi-object tracking for 3D reconstruction with hierarchical RL, on MuJoCo
docs_dir: docs
strict: true
# the build's own helper (the hook below) is not a page of the site
exclude_docs: |
  hooks.py
extra_css:
  - stylesheets/extra.css
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Environments: environments.md
  - Methods: methods.md
  - Design: design.md
  - Reconstruction and occluders: reconstruction.md
  - Training and sweeps: training.md
  - Recording, replay and video: recording.md
  - Results: results.md
  - Ablations: ablations.md
  - Benchmarks: benchmarks.md
  - Errors and limits: errors.md
  - API reference: api.md
  - Changelog: changelog.md
hooks:
  - docs/hooks.py
validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            # a parameter without an annotation is documented by its Args line alone; a Returns
            # section is one item, however its lines wrap
            docstring_options: {warn_missing_types: false, returns_multiple_items: false}
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            show_signature_annotations: true
            separate_signature: true
            signature_crossrefs: true
            line_length: 88
            docstring_section_style: table
            merge_init_into_class: true
            filters: ["!^_"]
