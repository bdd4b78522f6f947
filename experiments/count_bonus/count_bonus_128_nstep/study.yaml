study:
  out_dir: experiments/count_bonus/count_bonus_128_nstep
  seeds:
  - 0
  conditions:
  - name: deep_fourier_bonus_05_decay_128_floor002_buffer_200k_nstep10_target_argmax
    config: count_bonus_128.yaml
    overrides:
    - train.buffer_size=200000
    - agent.dqn.n_step=10
    - train.eval_network=target
    - train.eval_temperature=0
    - train.keep_checkpoints=40
  - name: deep_fourier_bonus_05_decay_128_floor002_buffer_200k_nstep30_target_argmax
    config: count_bonus_128.yaml
    overrides:
    - train.buffer_size=200000
    - agent.dqn.n_step=30
    - train.eval_network=target
    - train.eval_temperature=0
    - train.keep_checkpoints=40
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
