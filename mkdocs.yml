site_name: lvibra
site_description: "The L-VIBRA assembly cell with real kinematics: plan, learn and simulate a robot cell beside people."
repo_name: lvibra
strict: true
docs_dir: docs
site_dir: site

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - navigation.footer
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      primary: indigo
      toggle: {icon: material/brightness-7, name: Dark mode}
    - scheme: slate
      primary: indigo
      toggle: {icon: material/brightness-4, name: Light mode}

nav:
  - Home: index.md
  - Tutorial: tutorial.md
  - How-to guides:
      - Bring your own robot: how-to/own-robot.md
      - Two and more arms: how-to/several-arms.md
      - People and the safety modes: how-to/people-and-safety.md
      - Train at scale and sweep: how-to/scale-out.md
      - Replay in the browser: how-to/replay.md
      - Export to ROS 2 tools: how-to/ros2-export.md
      - Gymnasium, SB3 and PettingZoo: how-to/gymnasium.md
  - Reference:
      - Commands: reference/cli.md
      - Cell files: reference/cell-files.md
      - Cell-file fields: reference/cell-fields.md
      - Files lvibra writes: reference/files.md
      - Python API: reference/api.md
  - Explanation:
      - The paper and what we add: explanation/paper.md
      - Motion and durations: explanation/motion.md
      - The compact learner: explanation/compact-learner.md
      - The society and authority: explanation/society.md
      - Several arms as a Markov game: explanation/several-arms.md
      - Guarantees and how they are tested: explanation/guarantees.md
      - Benchmarks: explanation/benchmarks.md
      - Architecture: explanation/architecture.md
  - Changelog: changelog.md

extra_css:
  - stylesheets/extra.css

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - gen-files:
      scripts:
        - docs/gen_reference.py
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true
            extensions:
              - docs/griffe_roles.py:SphinxRoles

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
