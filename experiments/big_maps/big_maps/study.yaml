study:
  out_dir: experiments/big_maps/big_maps
  seeds:
  - 0
  conditions:
  - name: deep_128
    config: big_128.yaml
    overrides: []
  - name: tabular_128
    config: paper_tabular.yaml
    overrides:
    - env.map=generated:128x128:0
    - env.task.max_steps=2048
  episodes: 300
  eval_every: 25
  eval_episodes: 4
  competent_success: 0.9
  threads: 1
  launcher: serial
  workers: 2
  ray_address: ''
  ray_retries: 2
  lockstep: true
  lockstep_slots: 16
  shard_runs: 0
  smoothing_window: 10
  bootstrap_resamples: 2000
