study:
  out_dir: experiments/count_bonus/count_bonus_128_snr_shaping
  seeds:
  - 0
  - 1
  - 2
  conditions:
  - name: deep_fourier_bonus_05_decay_128_floor002_buffer_200k_snr10_target_argmax
    config: count_bonus_128.yaml
    overrides:
    - train.buffer_size=200000
    - env.task.snr_progress_weight=10
    - train.eval_network=target
    - train.eval_temperature=0
    - train.keep_checkpoints=40
  - name: tabular_128_snr10
    config: paper_tabular.yaml
    overrides:
    - env.map=generated:128x128:0
    - env.task.max_steps=2048
    - env.task.step_penalty=0.1
    - env.task.snr_progress_weight=10
    - agent.exploration.decay=0.995
    - agent.exploration.floor=0.02
    - agent.tabular.lr_decay=0.995
  episodes: 900
  eval_every: 25
  eval_episodes: 16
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
