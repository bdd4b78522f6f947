# Seed 0 of configs/study_count_bonus_128_target_eval.yaml for 1500 episodes instead of 900
# (its training successes were still rising at 900: 12 14 15 31 40 per 50 from episode 651).
# The schedules are per episode, not per budget (the bonus and temperature at 0.995, the
# floor 0.02 from episode 780; w_P = 0, so the cue phase's length acts on nothing), so its
# first 900 episodes train as that run's do.
#   python train.py --config configs/study_count_bonus_128_target_eval_1500.yaml   # writes results/count_bonus_128_target_eval_1500/
study:
  out_dir: results/count_bonus_128_target_eval_1500
  seeds: [0]
  episodes: 1500
  eval_every: 25
  eval_episodes: 16
  shard_runs: 1
  launcher: processes
  workers: 1
  conditions:
    - name: deep_fourier_bonus_05_decay_128_floor002_buffer_200k_target_tau001
      config: count_bonus_128.yaml
      overrides:
        - train.buffer_size=200000
        - train.eval_network=target
        - train.eval_temperature=0.01
        - train.keep_checkpoints=40
