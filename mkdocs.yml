# A docs site over docs/ (optional: pip install mkdocs && mkdocs serve); the README links the same pages.
site_name: uav_jsbsim
docs_dir: docs
nav:
  - Aircraft and cross-check: aircraft.md
  - Controllers: controllers.md
  - Guidance and formation: guidance.md
  - Wind: wind.md
  - Campaigns: campaigns.md
  - Performance: performance.md
  - Mission-file reference: missions.md
  - Command line: cli.md
markdown_extensions:
  - tables
  - toc:
      permalink: true
