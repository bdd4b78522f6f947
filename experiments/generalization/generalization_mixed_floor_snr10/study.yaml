study:
  out_dir: experiments/generalization/generalization_mixed_floor_snr10
  seeds:
  - 0
  - 1
  - 2
  conditions:
  - name: instrumental_floor_snr10
    config: generalize_mixed.yaml
    overrides:
    - agent.exploration.floor=0.02
    - env.task.snr_progress_weight=10
  episodes: null
  eval_every: 25
  eval_episodes: 4
  competent_success: 0.9
  threads: 1
  launcher: serial
  workers: 1
  ray_address: ''
  ray_retries: 2
  lockstep: true
  lockstep_slots: 16
  shard_runs: 0
  smoothing_window: 10
  bootstrap_resamples: 2000
