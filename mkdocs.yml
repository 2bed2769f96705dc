# The documentation site: `pip install '.[docs]' && mkdocs build --strict` (CI builds it
# into a temporary directory). Why mkdocs-material: docs/index.md, "About this site".
site_name: cmr-kb
site_description: Controller model replacement for flexible structures that change form suddenly
docs_dir: docs
strict: true
# The hooks, the tools and the recorded benchmark JSON live under docs/ beside the pages
# they feed, but are not pages themselves.
exclude_docs: |
  hooks/
  tools/
  benchmarks/
validation:
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

hooks:
  - docs/hooks/cli_reference.py
  - docs/hooks/api_reference.py
  - docs/hooks/benchmarks.py
  - docs/hooks/include.py

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          # The checkout's source, not an installed copy.
          paths: ["."]
          options:
            # Some docstrings carry prose after their Parameters section, which numpy-style
            # parsing reads as parameters; the page is right without these warnings.
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true

nav:
  - Home: index.md
  - Set up: setup.md
  - Tutorials:
      - The adaptive loop: tutorials/adaptive-loop.md
      - Identifying a packet: tutorials/identify-packet.md
      - Authoring a knowledge file: tutorials/authoring.md
  - Guides:
      - Knowledge base (kb): guides/kb.md
      - Structures: guides/structures.md
      - Measurement: guides/measure.md
      - Identification: guides/identify.md
      - Controller design: guides/control.md
      - Monitoring and rules: guides/rules.md
      - The adaptive loop: guides/loop.md
      - Faults in the loop: guides/faults.md
      - Campaigns: guides/campaigns.md
      - Terminal UI: guides/tui.md
  - Reference:
      - Command line: reference/cli.md
      - File formats: reference/formats.md
      - JSON outputs: reference/json.md
      - Input checks and outputs: reference/inputs.md
      - API:
          - Overview: reference/api/index.md
          - base: reference/api/base.md
          - kb: reference/api/kb.md
          - structures: reference/api/structures.md
          - modal: reference/api/modal.md
          - measure: reference/api/measure.md
          - identify: reference/api/identify.md
          - control: reference/api/control.md
          - rules: reference/api/rules.md
          - loop: reference/api/loop.md
          - campaigns: reference/api/campaigns.md
  - Explanations:
      - The model evaluation J: explanation/j.md
      - The searches: explanation/searches.md
      - Moerder-Calise output feedback: explanation/moerder-calise.md
      - Architecture and layers: explanation/architecture.md
      - The paper and the project: explanation/paper.md
  - Performance: performance.md
  - Changelog: changelog.md
