# The documentation as a site: `pip install -e ".[docs]"`, then `mkdocs serve` (or `mkdocs build`,
# which tests/test_docs.py runs in strict mode). The API reference is generated from the docstrings.
site_name: swarmtrack
site_description: Cooperative multi-target tracking by UAV swarms with multi-agent reinforcement learning
docs_dir: docs
site_dir: site
nav:
  - Home: index.md
  - The environment: environment.md
  - The environment model: model.md
  - The learners: algorithms.md
  - Training: training.md
  - Formats: formats.md
  - Learning: learning.md
  - Reproducing the paper: reproduce.md
  - Speed: speed.md
  - API reference: api.md
validation:
  links:
    not_found: info  # links out of docs/ (the README, results/, src/) are for readers of the repository
    unrecognized_links: info
    anchors: warn
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            show_source: false
            docstring_style: sphinx
            members_order: source
            show_root_heading: true
            heading_level: 2
