study:
  out_dir: experiments/map_sizes/map_sizes_visits_floor_128_buffer_cell005_floor0005_rerun
  seeds:
  - 2
  - 3
  - 4
  - 5
  conditions:
  - name: deep_fourier_visits_cell005_floor0005_128_buffer_200k
    config: paper_instrumental.yaml
    overrides:
    - env.map=generated:128x128:0
    - env.task.max_steps=2048
    - env.task.step_penalty=0.1
    - agent.network.position_octaves=7
    - env.task.observe_visits=true
    - env.task.new_cell_reward=0.05
    - agent.exploration.decay=0.985
    - agent.exploration.floor=0.005
    - train.buffer_size=200000
  episodes: 600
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
