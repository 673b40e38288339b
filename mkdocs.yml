# A docs site over docs/ (optional: pip install mkdocs && mkdocs serve); the README links the same pages.
site_name: uav_jsbsim
docs_dir: docs
nav:
  - Home: index.md
  - Aircraft and cross-check: aircraft.md
  - JSBSim's fleet: fleet.md
  - Controllers: controllers.md
  - Guidance and formation: guidance.md
  - Wind: wind.md
  - Sensors and estimation: sensing.md
  - The link between members: comms.md
  - Campaigns: campaigns.md
  - Replay (Tacview, Google Earth, FlightGear): replay.md
  - Learning environments: envs.md
  - Performance: performance.md
  - Mission-file reference: missions.md
  - Command line: cli.md
validation:
  anchors: warn
markdown_extensions:
  - tables
  - toc:
      permalink: true
