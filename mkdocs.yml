site_name: hylos
site_description: Stability and traction of wheel-legged, reconfigurable vehicles (Grand et al., Hylos)
repo_name: hylos
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  hooks/
theme:
  name: material
  font: false  # the system's fonts: the site needs no network (no Google Fonts)
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      primary: teal
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.details
extra_css:
  - css/math.css
hooks:
  - docs/hooks/cli_help.py
  # equations rendered to MathML at build time: the site needs no network (no MathJax CDN)
  - docs/hooks/math_offline.py
plugins:
  - search
  - mkdocs-jupyter:
      include: ["tutorials/*.py"]
      # make docs executes them; make test runs them in tests/test_tutorials.py and builds
      # the site without executing again (HYLOS_DOCS_EXECUTE=false)
      execute: !ENV [HYLOS_DOCS_EXECUTE, true]
      allow_errors: false
      include_source: true
      kernel_name: python3
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            # the docstrings are free-form numpy style ("name : what [unit]"); griffe's
            # per-line complaints about them are not errors of the site (--strict still fails
            # on broken links, missing pages or API objects and on a notebook that raises)
            docstring_options:
              warnings: false
            show_source: false
            show_root_heading: true
            show_signature_annotations: false
            separate_signature: true
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true
            show_if_no_docstring: false
            heading_level: 2
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Concepts:
      - The paper's model: concepts.md
      - Conventions and the paper's slips: conventions.md
      - Stability margins and traction-optimal forces: margins.md
  - Vehicles: vehicle-files.md
  - Scenarios: scenarios.md
  - Campaigns: campaigns.md
  - Command line: cli.md
  - Output files and errors: outputs.md
  - Reproducing the paper:
      - What it runs: reproduction.md
      - The report and its verdicts: report.md
  - Video, viewer, Rerun: video.md
  - Tutorials:
      - Analyze a slope: tutorials/analyze_a_slope.py
      - Bring your own URDF: tutorials/own_urdf.py
      - A controlled run and its plots: tutorials/controlled_run.py
  - API reference:
      - Top level: api/index.md
      - Analysis and criteria: api/analysis.md
      - Postures: api/posture.md
      - Vehicles and models: api/model.md
      - Terrains: api/terrain.md
      - Posture control: api/control.md
      - Simulation: api/sim.md
      - Campaigns: api/campaign.md
      - Errors: api/errors.md
