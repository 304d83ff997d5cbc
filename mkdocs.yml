site_name: avos
site_description: Active visual object search — explore, approach and terminate — on AVD-format scans
repo_name: avos
copyright: avos contributors, MIT licence

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - navigation.footer
    - navigation.indexes
    - search.highlight
    - search.suggest
    - content.code.copy
    - toc.follow
  palette:
    - scheme: default
      primary: indigo
      toggle: {icon: material/brightness-7, name: Dark mode}
    - scheme: slate
      primary: indigo
      toggle: {icon: material/brightness-4, name: Light mode}

# A committed `avos report` folder's report.md is included by the index.md beside it, not a page of its own; the
# CLI page's generator is a script, not a page.
exclude_docs: |
  results/demo-fast/report.md
  make_cli_page.py

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn  # with --strict a link to a missing heading fails the build

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - mdx_truly_sane_lists  # lists nest by 2 spaces, as `avos report` and GitHub write them

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [plugins]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            merge_init_into_class: true
            show_signature_annotations: true
            separate_signature: true
            filters: ["!^_"]

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Guides:
      - The task: guides/task.md
      - The synthetic world: guides/synthetic-world.md
      - Real AVD: guides/real-avd.md
      - Configs: guides/configs.md
      - The learners and the env as a library: guides/library.md
      - Sweeps: guides/sweeps.md
      - Scale-out with Ray: guides/ray.md
      - Held-out validation and larger worlds: guides/generalisation.md
      - Success against the number of training scans: guides/scaling.md
      - How the intervals are computed: guides/statistics.md
      - Learner speed: guides/learner-speed.md
  - Departures from the paper: departures.md
  - Results:
      - results/index.md
      - Does the agent beat the baselines?: results/paper-world.md
      - Where it loses, and why: results/where-ours-loses.md
      - More training scans: results/more-scans.md
      - What was tried for the failing cells: results/what-was-tried.md
      - Learning on the small world: results/small-world.md
      - The learners on CartPole: results/cartpole.md
      - The world and its perception: results/world.md
      - What the demo gives: results/demo.md
      - The fast demo's report: results/demo-fast/index.md
      - History (earlier rounds): results/history.md
  - Benchmarks: benchmarks.md
  - Reference:
      - sb3_drqn: reference/sb3_drqn.md
      - avos.env: reference/env.md
      - avos.evaluation: reference/evaluation.md
      - CLI: reference/cli.md
