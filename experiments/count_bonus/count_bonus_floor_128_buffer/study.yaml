study:
  out_dir: experiments/count_bonus/count_bonus_floor_128_buffer
  seeds:
  - 1
  - 2
  conditions:
  - name: deep_fourier_bonus_05_decay_128_floor002_buffer_200k
    config: paper_instrumental.yaml
    overrides:
    - env.map=generated:128x128:0
    - env.task.max_steps=2048
    - env.task.step_penalty=0.1
    - agent.network.position_octaves=7
    - agent.exploration.count_bonus=0.5
    - agent.exploration.count_bonus_decay=0.995
    - agent.exploration.decay=0.995
    - agent.exploration.floor=0.02
    - train.buffer_size=200000
  episodes: 900
  eval_every: 25
  eval_episodes: 4
  competent_success: 0.9
  threads: 1
  launcher: processes
  workers: 2
  ray_address: ''
  ray_retries: 2
  lockstep: true
  lockstep_slots: 16
  shard_runs: 1
  smoothing_window: 10
  bootstrap_resamples: 2000
