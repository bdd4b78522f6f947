study:
  out_dir: experiments/count_bonus/count_bonus_decay
  seeds:
  - 0
  - 1
  conditions:
  - name: deep_fourier_bonus_05_decay_64
    config: paper_instrumental.yaml
    overrides:
    - env.map=generated:64x64:0
    - env.task.max_steps=1024
    - env.task.step_penalty=0.1
    - agent.network.position_octaves=7
    - agent.exploration.count_bonus=0.5
    - agent.exploration.count_bonus_decay=0.99
  episodes: 600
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
  shard_runs: 2
  smoothing_window: 10
  bootstrap_resamples: 2000
