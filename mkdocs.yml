site_name: formation-testbed
site_description: Egerstedt & Hu formation-constrained multi-agent control on URDF differential-drive robots in PyBullet
docs_dir: docs
# the site is built by tests/test_docs.py (mkdocs build --strict) and by `mkdocs build` / `mkdocs serve`
theme:
  name: material
  font: false   # no web fonts fetched: the site reads offline
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    primary: indigo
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
            docstring_style: null   # the docstrings are prose (units, equations), not Google or NumPy sections
            show_source: false
            show_root_heading: true
            heading_level: 2
            members_order: source
            filters: ["!^_"]
hooks:
  - tools/mkdocs_hooks.py   # every page under docs/ not named below joins the nav under "Topics"
nav:
  - Home: index.md
  - User guide:
      - Run a scenario: guide/run.md
      - What a run writes: guide/outputs.md
      - The paper in code: guide/paper.md
      - Your own controller: guide/controllers.md
      - Plan around obstacles: guide/planning.md
      - Sweeps: guide/sweeps.md
      - Faults, links, estimation: guide/realism.md
      - Fault campaigns: guide/campaigns.md
      - The safety filter: guide/safety-filter.md
      - Learning: guide/learning.md
      - The robot and the physics: guide/robot.md
      - Known limitations: guide/limitations.md
  - Reference:
      - Scenario fields: scenario-fields.md
      - Performance: performance.md
      - Architecture: architecture.md
      - Development: development.md
  - API:
      - testbed: api/testbed.md
      - testbed.scenario: api/scenario.md
      - controllers: api/controllers.md
      - Worlds and the loop: api/loop.md
      - Sweeps and environments: api/sweep-envs.md
