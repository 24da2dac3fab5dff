site_name: HP-RNNPB toolkit
site_description: Predictive sensorimotor models of the HP-RNNPB kind on a simulated NAO
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
  palette:
    scheme: default
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences:
      custom_fences:
        - name: mermaid
          class: mermaid
          format: !!python/name:pymdownx.superfences.fence_code_format
  - pymdownx.highlight
  - pymdownx.inlinehilite
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: sphinx
            extensions:
              - docs/_ext/rst_docstrings.py:RstDocstrings
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            members_order: source
            merge_init_into_class: true
            show_signature_annotations: true
            separate_signature: true
            filters: ["!^_"]
exclude_docs: |
  _ext/
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Guides:
      - The env manual: env.md
      - The forward model in the loop: wrapper.md
      - Pretrain a forward model on your own movements: own-movements.md
      - Train a tracking policy with SB3 / rl-zoo3: tracking-policies.md
  - Benchmarks:
      - Overview: benchmarks.md
      - The paper: results/reproduce_paper.md
      - The paper, simulator data: results/sim/reproduce_paper.md
      - How fit's recipe was chosen: results/self_organisation.md
      - Halving the screening: results/halving.md
      - Sweeps: results/sweep.md
      - Forward-model sweep: results/forward_sweep/sweep.md
      - The paper's optimizer: results/paper_optimizer.md
      - Object permanence: results/occlusion.md
      - Object permanence, family models: results/family/occlusion.md
      - Object permanence, seed by seed: results/model_seeds.md
      - Object permanence, family models seed by seed: results/family/model_seeds.md
      - Violation of expectation: results/voe.md
      - Violation of expectation, family model: results/family/voe.md
      - Predictive tracking: results/tracking.md
      - "The long id's fill-in, part by part": results/fill_in_parts.md
      - "The long id's fill-in, an ensemble of forward models": results/ensemble.md
      - Predictive tracking at 400k env steps: results/tracking_400k/tracking.md
      - "Predictive tracking at 800k env steps (the short id)": results/tracking_800k/tracking.md
      - "Predictive tracking at 400k, development checkpoints": results/tracking_400k/best/tracking.md
      - "Predictive tracking at 800k, development checkpoints": results/tracking_800k/best/tracking.md
      - Speed: results/speed.md
      - Soak: results/soak.md
      - Design notes: results/design_notes.md
  - Architecture: architecture.md
  - Design: design.md
  - NAO's numbers: nao_facts.md
  - API reference:
      - hprnnpb: api/hprnnpb.md
      - nao_observe_env: api/nao_observe_env.md
      - hpcommon: api/hpcommon.md
