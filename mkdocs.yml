site_name: swarm-env
site_description: A PettingZoo quadrotor-swarm environment under strikes, with the paper's CCC reference policy
repo_url: https://github.com/swarm-env/swarm-env
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Environment reference: env.md
  - Strikes and scenarios: strikes.md
  - The CCC policy: ccc.md
  - Communication and distributed CCC: communication.md
  - Reproduction record: reproduction.md
  - Fig. 13 comparison: fig13.md
  - Learned repair: learning.md
  - Engine and SB3 VecEnv: vec-env.md
  - Ray RLlib: rllib.md
  - TorchRL and BenchMARL: torchrl.md
  - MARL baselines: benchmark.md
  - Learned decentralised repair: decentralised.md
  - Performance: performance.md
  - Backends (numpy, numba, torch): backends.md
  - Design: design.md
  - Error policy: errors.md
  - Troubleshooting: troubleshooting.md
  - Changelog: changelog.md
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
