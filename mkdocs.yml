# The documentation site: MkDocs + Material + mkdocstrings (API reference) +
# mkdocs-jupyter (the executed tutorials). Build it with `planarm docs` (executes the
# tutorials, generates the API pages, runs `mkdocs build --strict` and serves the site
# on 127.0.0.1); the tools are the extra planarm[docs]. No network at build or view
# time: no web fonts, no CDN scripts (search and the theme's assets are local).
site_name: planarm
site_description: Model, simulate and control planar serial robot manipulators
repo_name: planarm
docs_dir: docs
strict: true
use_directory_urls: false

theme:
  name: material
  font: false            # no Google fonts: the system's fonts
  features:
    - navigation.sections
    - navigation.top
    - search.highlight
    - content.code.copy
  palette:
    - scheme: default
      primary: indigo

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.details

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_signature_annotations: false
            separate_signature: true
            merge_init_into_class: true
            filters: ["!^_"]
  - mkdocs-jupyter:
      execute: false           # executed beforehand by planarm docs (nbclient)
      include: ["*.ipynb"]
      cache: false
      custom_mathjax_url: ../js/no-mathjax.js
      include_source: true
      include_requirejs: false
      ignore_h1_titles: true

validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: info
    unrecognized_links: warn

nav:
  - Home: index.md
  - Tutorials:
      - The report in 15 minutes: tutorials/report-in-15-minutes.ipynb
      - Why the report's numbers differ: tutorials/why-the-numbers-differ.ipynb
      - A robustness study: tutorials/robustness.ipynb
      - Writing your own controller: tutorials/custom-controller.ipynb
      - "Interaction: wall, adaptive, singularity": tutorials/interaction.ipynb
      - Another arm from TOML or URDF: tutorials/another-arm.ipynb
      - "Linear control: linearise, LQR, TVLQR": tutorials/linear-control.ipynb
      - "Learning: ILC, Gymnasium, a trained policy": tutorials/learning-control.ipynb
  - Guide:
      - Kinematics and dynamics: kinematics-dynamics.md
      - Joint limits: limits.md
      - Symbolic equations of motion: symbolic.md
      - Simulation, controllers and experiments: simulation.md
      - Writing your own controller: custom-controllers.md
      - Beyond the report: interaction.md
      - Adaptive control: adaptive.md
      - "Linear control: LQR, TVLQR, python-control": linear-control.md
      - "Learning control: ILC, Gymnasium": learning-control.md
      - Workspace analysis: workspace.md
      - Robustness sweeps: sweeps.md
      - Actuators and sensors: actuators.md
      - "From the lab: identification": lab.md
      - The reproduction report: reproduce.md
      - Report errata: report-errata.md
      - Errors and what they mean: errors.md
      - Types and static checks: typing.md
  - About the site: site.md
