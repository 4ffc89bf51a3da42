site_name: massprops
site_description: >-
  SAFER mass-property estimation (Tanygin & Williams 1997) as a Gymnasium environment, with
  PPO excitation policies, the information limit and the real jetpack's errors.
docs_dir: docs
# docs/hooks/ holds the build's own code, not pages.
exclude_docs: |
  hooks/
strict: true
validation:
  links:
    absolute_links: warn
    unrecognized_links: warn
    anchors: warn
  omitted_files: warn
  not_found: warn

theme:
  name: material
  # the math (KaTeX, below) and every other asset come from the site itself: no fonts or
  # scripts from elsewhere, so the pages render offline
  font: false
  features:
    - content.code.copy
    - navigation.sections
    - navigation.top
    - toc.follow
  palette:
    - scheme: default

hooks:
  # the committed figures of results/ as site files, the CLI's help text in cli.md and
  # the API pages' module lists
  - docs/hooks/results_figures.py
  - docs/hooks/cli_help.py
  - docs/hooks/api_modules.py
  # a list may follow a paragraph line without a blank line between, as docstrings write it
  - docs/hooks/markdown_lists.py

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  # $...$ inline and $$...$$ displayed, left for KaTeX (javascripts/katex-init.js renders them)
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.superfences
  # committed tables (results/*/evaluation/*.md) included as they are; a missing file fails
  - pymdownx.snippets:
      base_path: [.]
      check_paths: true

extra_javascript:
  - javascripts/katex/katex.min.js
  - javascripts/katex-init.js

extra_css:
  - javascripts/katex/katex.min.css
  - stylesheets/extra.css

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_symbol_type_heading: true
            members_order: source
            heading_level: 2
            filters: ["!^_"]
            show_if_no_docstring: false
            separate_signature: true
            line_length: 76
            show_signature_annotations: true
            # a module's long constants (tables, tuples of names) stay in the source
            show_attribute_values: false
            docstring_section_style: list
            merge_init_into_class: true

nav:
  - Home: index.md
  - The environment: environment.md
  - The registered worlds: environments.md
  - Reproducing the paper: reproduction.md
  - The information limit: information-limit.md
  - Realism: realism.md
  - Results: results.md
  - Leaderboard: leaderboard.md
  - Training that converges: training.md
  - Scaling out: scaling.md
  - Datasets for offline RL: datasets.md
  - Performance: performance.md
  - Command line: cli.md
  - Development: development.md
  - API:
      - Overview: api.md
      - massprops_env: api/massprops_env.md
      - massprops_env.core: api/core.md
      - agents: api/agents.md
