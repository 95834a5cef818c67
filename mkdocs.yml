site_name: quadpilot
site_description: >-
  Reference documentation of quadpilot, a 6-DOF quadrotor simulator and autopilot: the flight
  model, the controller, guidance and avoidance, the file formats, sweeps and how it is tested.
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - toc.follow
    - content.code.copy

nav:
  - Home: index.md
  - Using it: usage.md
  - Flight model: model.md
  - Wind and turbulence: wind.md
  - Aerodynamics: aerodynamics.md
  - Controller: control.md
  - Sensors and estimation: sensors.md
  - Guidance and avoidance: guidance.md
  - File formats: formats.md
  - The 3-D replay: view.md
  - Sweeps and batches: sweeps.md
  - Sweeps on a Dask cluster: cluster.md
  - Reinforcement learning: envs.md
  - Testing and speed: testing.md

# Links between pages, and the anchors they point at, are checked: a renamed heading that code
# or another page cites fails `mkdocs build --strict`.
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - toc:
      permalink: true
  - tables
  - admonition
  - attr_list
  - def_list
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.highlight
  - pymdownx.superfences

extra_javascript:
  - javascripts/mathjax.js
  - https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js
