study:
  out_dir: experiments/map_sizes/map_sizes_visits_256_snr10
  seeds:
  - 0
  - 1
  conditions:
  - name: deep_fourier_visits_snr10_256
    config: paper_instrumental.yaml
    overrides:
    - env.map=generated:256x256:0
    - env.task.max_steps=4096
    - env.task.step_penalty=0.1
    - agent.network.position_octaves=7
    - env.task.observe_visits=true
    - env.task.new_cell_reward=0.1
    - env.task.snr_progress_weight=10
  episodes: 300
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
