# The docs site: `mkdocs build --strict` (scripts/test and tests/test_docs.py run it).
# scripts/mkdocs_hooks.py makes the front page from README.md, the API reference from
# warpanim.EXPORTS, the gallery from the scenes, and fills benchmark figures from bench/results.json.
site_name: warpanim
site_description: Computer animation on NVIDIA Warp, with USD caches.
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
hooks:
  - scripts/mkdocs_hooks.py
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            # the docstrings say types and units in prose: no warning for a parameter without an annotation
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_root_heading: true
            show_root_full_path: false
            show_source: false
            show_if_no_docstring: true
            members_order: source
            filters: ["!^_"]
            heading_level: 3
            merge_init_into_class: true
            show_signature_annotations: false
validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
nav:
  - Home: index.md
  - Guides:
      - Rigging: guides/rigging.md
      - Animation: guides/animation.md
      - IK and locomotion: guides/ik-locomotion.md
      - Particles and cloth: guides/particles-cloth.md
      - Fluids (SPH): guides/fluids.md
      - Rigid bodies: guides/rigid-bodies.md
      - Grid fluids: guides/grid-fluids.md
      - USD and DCC tools: guides/usd-dcc.md
      - Sweeps and batches: guides/sweeps.md
      - The simulation core: guides/core.md
      - Gradients: guides/gradients.md
      - CPU threads and GPU: guides/cpu-gpu.md
      - The command line: guides/cli.md
  - Scene gallery: gallery.md
  - Benchmarks: benchmarks.md
  - API reference: api/index.md
