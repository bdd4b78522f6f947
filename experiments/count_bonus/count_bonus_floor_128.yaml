# The 64 x 64 recipe (experiments/count_bonus/count_bonus_floor_900.yaml: a fading count bonus and the
# temperature's floor at 0.02, which made both 64 x 64 seeds greedily competent) on the
# 128 x 128 map, where no deep run has yet reached the target. Both schedules fade at
# 0.995 per episode instead of 0.99 (the map has 4 times the cells), so the temperature
# reaches its floor near episode 780 of the 900:
#   python train.py --config experiments/count_bonus/count_bonus_floor_128.yaml   # writes experiments/count_bonus/count_bonus_floor_128/
study:
  out_dir: experiments/count_bonus/count_bonus_floor_128
  seeds: [0, 1]
  episodes: 900
  eval_every: 25
  eval_episodes: 4
  # One run per shard, the two shards side by side on the 2 cores (a lockstep run's curve
  # does not depend on its shard).
  shard_runs: 1
  launcher: processes
  workers: 2
  conditions:
    - name: deep_fourier_bonus_05_decay_128_floor002
      config: ../../configs/count_bonus_128.yaml
