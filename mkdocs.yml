# The documentation site: the README as its front page, the pages of docs/, and an API reference
# built from the docstrings (mkdocstrings, NumPy style). Build: pip install ".[docs]" && mkdocs build --strict
# (.ci/run does, with warnings as errors).
site_name: coahrs
site_description: Attitude and heading from inertial and magnetic sensors with the complementary observer of Fourati et al. (2014)
docs_dir: docs
site_dir: site
exclude_docs: |
  hooks.py
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
hooks:
  - docs/hooks.py
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences:
      custom_fences:
        - name: mermaid
          class: mermaid
          format: !!python/name:pymdownx.superfences.fence_code_format
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [python]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
            heading_level: 2
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - Guide:
      - The algorithm: algorithm.md
      - Conventions: conventions.md
      - Magnetometer calibration: calibration.md
      - Linear acceleration, DBA: motion.md
      - Tuning: tuning.md
      - Robustness: robustness.md
      - Body segments: body.md
      - Architecture: architecture.md
  - API reference:
      - coahrs: reference/coahrs.md
      - coahrs.pipeline and errors: reference/pipeline.md
      - coahrs.io: reference/io.md
      - coahrs.observer: reference/observer.md
      - coahrs.frames: reference/frames.md
      - coahrs.metrics and evaluation: reference/metrics.md
      - coahrs.magnetic and calibration: reference/magnetic.md
      - coahrs.motion: reference/motion.md
      - coahrs.sim: reference/sim.md
      - coahrs.body: reference/body.md
      - coahrs.joint_heading: reference/joint_heading.md
      - coahrs.reference (NumPy twin): reference/twin.md
      - coahrs.plotting and report: reference/plotting.md
      - coahrs.tuning and batch: reference/tuning.md
      - coahrs.quaternion, analysis, files: reference/helpers.md
