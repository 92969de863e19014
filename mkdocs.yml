# fpg-gym documentation site. Builds offline: `mkdocs build --strict` (or `mkdocs serve`).
# Needs the `docs` extra: pip install -e ".[docs]"
site_name: fpg-gym
site_description: Fisher-Preserving Guidance for diffusion policies, with Gymnasium environments to reproduce it.
docs_dir: docs
site_dir: site
use_directory_urls: false      # the built site also works opened from disk (file://), no server needed
exclude_docs: |
  hooks/

theme:
  name: material
  font: false                  # no Google Fonts: system fonts, nothing fetched at build or view time
  features:
    - navigation.sections
    - content.code.copy
  palette:
    - scheme: default
      toggle: {icon: material/brightness-7, name: Dark mode}
    - scheme: slate
      toggle: {icon: material/brightness-4, name: Light mode}

hooks:
  - docs/hooks/tutorials.py    # renders docs/tutorials/*.py (jupytext percent scripts) as pages

plugins:
  - search                     # lunr index built locally
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2
            merge_init_into_class: true
            show_signature_annotations: false
            separate_signature: true

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight:
      use_pygments: true

validation:                    # with --strict, every warning fails the build
  nav:
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

nav:
  - Home: index.md
  - Architecture: architecture.md
  - Tutorials:
      - Quickstart on Maze2D: tutorials/quickstart_maze2d.md
      - Wrapping a LeRobot or Diffusion Policy checkpoint: tutorials/wrap_checkpoint.md
      - A LeRobot image policy on PushT: tutorials/lerobot_pusht_pixels.md
      - Writing a guidance loss: tutorials/custom_guidance_loss.md
      - TFDS as an uncertainty signal: tutorials/tfds_uncertainty.md
      - An SB3 agent in the same loop: tutorials/sb3_same_loop.md
  - Guide:
      - The sampler: sampler.md
      - "The Fisher normal: estimators, accuracy, cost": fisher_normal.md
      - The agent: agent.md
      - Guidance losses: guidance.md
      - Policies and checkpoints: policies.md
      - Diffusion Policy checkpoints: checkpoints_dp.md
      - LeRobot checkpoints: checkpoints_lerobot.md
      - Evaluation runner: evaluation.md
      - PointMaze (gymnasium-robotics): pointmaze.md
      - ImageNav policies and localisation: policies_imagenav.md
  - Environments:
      - Maze2D: envs/maze2d.md
      - PushT: envs/pusht.md
      - PushT data: envs/pusht_data.md
      - ImageNav: envs/imagenav.md
  - Results:
      - "Seeds: what each range is for": seeds.md
      - Maze2D results: maze2d_results.md
      - Maze2D guidance-strength study: guidance_study.md
      - PushT keep-out guidance study: guidance_study_pusht.md
      - ImageNav clearance guidance study: guidance_study_imagenav.md
      - PushT results: pusht_results.md
      - ImageNav results: imagenav_results.md
      - Benchmarks: benchmarks.md
      - History:
          - "Maze2D results, previous planner (v4)": history/maze2d_v4.md
          - "Maze2D guidance study, previous planner (v4)": history/guidance_study_v4.md
          - "Model card, previous planner (v4)": results/history/maze2d-v4/MODEL_CARD.md
          - "Maze2D results, previous planner (v3)": history/maze2d_v3.md
          - "Maze2D guidance study, previous planner (v3)": history/guidance_study_v3.md
          - "Model card, previous planner (v3)": results/history/maze2d-v3/MODEL_CARD.md
          - "ImageNav results, v1 checkpoints": history/imagenav_v1.md
          - "Model card, ImageNav NoMaD-style v1": results/history/imagenav-v1/MODEL_CARD_imagenav.md
          - "Model card, ImageNav ViNT-style v1": results/history/imagenav-v1/MODEL_CARD_imagenav_vint.md
          - "ImageNav results, v5 with leading DDIM spacing": history/imagenav_v5_leading.md
          - "ImageNav clearance study, v5 with leading DDIM spacing": history/guidance_study_imagenav_v5_leading.md
          - "Retired setting, ImageNav v5 leading DDIM spacing": results/history/imagenav-v5-leading/RETIRED_SETTING.md
          - "ImageNav results, NoMaD-style v2 (step 24,000)": history/imagenav_v2.md
          - "ImageNav clearance study, v2 (step 24,000)": history/guidance_study_imagenav_v2.md
          - "Model card, ImageNav NoMaD-style v2 (step 24,000)": results/history/imagenav-v2/MODEL_CARD_imagenav.md
          - "ImageNav results, NoMaD-style v2 at step 18,000": history/imagenav_v2_step18000.md
          - "ImageNav clearance study, v2 at step 18,000": history/guidance_study_imagenav_v2_step18000.md
          - "Model card, ImageNav NoMaD-style v2 at step 18,000": results/history/imagenav-v2-step18000/MODEL_CARD_imagenav.md
          - "ImageNav table, ViNT-style v2 baseline": history/imagenav_vint_v2.md
          - "Model card, ImageNav ViNT-style v2": results/history/imagenav-vint-v2/MODEL_CARD_imagenav_vint.md
  - API reference:
      - fpg_gym and fpg_gym.envs: api/fpg_gym.md
      - fpg_gym.core: api/core.md
      - fpg_gym.policies: api/policies.md
      - fpg_gym.wrappers: api/wrappers.md
      - fpg_gym.evaluation: api/evaluation.md
      - fpg_gym.tasks:
          - Overview: api/tasks.md
          - fpg_gym.tasks.maze2d: api/tasks/maze2d.md
          - fpg_gym.tasks.pusht: api/tasks/pusht.md
          - fpg_gym.tasks.imagenav: api/tasks/imagenav.md
          - fpg_gym.tasks.pointmaze: api/tasks/pointmaze.md
      - fpg_gym.baselines: api/baselines.md
      - fpg_gym.bench: api/bench.md
      - fpg_gym.cli: api/cli.md
