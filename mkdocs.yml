site_name: swarm_marl
site_description: >-
  Swarm-to-swarm engagement reinforcement learning after Demir & Ure: one batched engine
  with PettingZoo, Gymnasium and TorchRL views, TD3 training and PSRO self-play.
docs_dir: docs
site_dir: site

validation:
  omitted_files: info
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

theme:
  name: material
  features:
    - content.code.copy
    - navigation.sections
    - navigation.top
    - search.suggest
    - toc.follow
  palette:
    - scheme: default
      toggle:
        icon: material/brightness-7
        name: Dark mode
    - scheme: slate
      toggle:
        icon: material/brightness-4
        name: Light mode

nav:
  - Home: index.md
  - Environment: environment.md
  - Scenarios: scenarios.md
  - Training: training.md
  - Self-play: selfplay.md
  - Cluster (Ray): scaling.md
  - Speed: speed.md
  - Results:
      - results/index.md
      - Main job: results/main_job.md
      - Paper curriculum: results/paper_curriculum.md
      - Scenario suite: results/scenario_suite.md
      - Learned attackers: results/exploit.md
      - Robustness: results/robustness.md
      - Against the heuristic: results/heuristic_gaps.md
      - PSRO and the league: results/selfplay.md
      - The learner: results/learner.md
      - Fewer updates per frame: results/learning_curves.md
  - Other libraries: other_libraries.md
  - Contributing: contributing.md
  - API reference:
      - api/index.md
      - swarm_marl: api/swarm_marl.md
      - swarm_marl.config: api/config.md
      - swarm_marl.stats: api/stats.md
      - swarm_marl.engine: api/engine.md
      - swarm_marl.adversaries: api/adversaries.md
      - swarm_marl.sides: api/sides.md
      - swarm_marl.views: api/views.md
      - swarm_marl.evaluation: api/evaluation.md
      - swarm_marl.train: api/train.md
      - swarm_marl.selfplay: api/selfplay.md

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            # The docstrings are short Markdown prose, not Google/NumPy sections.
            docstring_style: null
            show_root_heading: true
            show_root_full_path: true
            show_source: false
            show_submodules: false
            show_if_no_docstring: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2
            separate_signature: true
            show_signature_annotations: true
            signature_crossrefs: false

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.highlight:
      anchor_linenums: true
  - pymdownx.inlinehilite
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: [.]
      check_paths: true
