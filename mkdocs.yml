site_name: mpo-lightning
site_description: Place categorization from panoramic LiDAR scans (Nakashima et al. 2018), on PyTorch Lightning and Hydra
docs_dir: docs
site_dir: site
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
extra_css:
  - stylesheets/extra.css
markdown_extensions:
  - tables
  - toc:
      permalink: true
nav:
  - Home: index.md
  - The Python API: api.md
  - Real data: real-data.md
  - The embedded simulator: simulator.md
  - Sim-to-real: sim-to-real.md
  - Training and configs: training.md
  - The model zoo: models.md
  - Tables and the ledger: tables.md
  - Explaining: explaining.md
  - On a robot: robot.md
  - When things go wrong: troubleshooting.md
  - Performance: performance.md
  - Developing: developing.md
