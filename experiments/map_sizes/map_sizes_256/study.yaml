study:
  out_dir: experiments/map_sizes/map_sizes_256
  seeds:
  - 0
  conditions:
  - name: deep_fourier_256
    config: paper_instrumental.yaml
    overrides:
    - env.map=generated:256x256:0
    - env.task.max_steps=4096
    - env.task.step_penalty=0.1
    - agent.network.position_octaves=7
  - name: tabular_256
    config: paper_tabular.yaml
    overrides:
    - env.map=generated:256x256:0
    - env.task.max_steps=4096
    - env.task.step_penalty=0.1
    - agent.exploration.decay=0.99
    - agent.tabular.lr_decay=0.99
  episodes: 300
  eval_every: 25
  eval_episodes: 4
  competent_success: 0.9
  threads: 1
  launcher: processes
  workers: 2
  ray_address: ''
  ray_retries: 2
  lockstep: false
  lockstep_slots: 16
  shard_runs: 0
  smoothing_window: 10
  bootstrap_resamples: 2000
