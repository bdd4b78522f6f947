# experiments/count_bonus/count_bonus_floor_128.yaml with the temperature's floor at 0.05 instead of
# 0.02. There the first successes on 128 x 128 came at temperatures from 0.05 down to 0.02
# and stopped once the floor of 0.02 was reached (episode 780); here the temperature stays
# at 0.05 from episode 598 on, everything else (seeds included) unchanged:
#   python train.py --config experiments/count_bonus/count_bonus_floor005_128.yaml   # writes experiments/count_bonus/count_bonus_floor005_128/
study:
  out_dir: experiments/count_bonus/count_bonus_floor005_128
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
    - name: deep_fourier_bonus_05_decay_128_floor005
      config: ../../configs/count_bonus_128.yaml
      overrides: [agent.exploration.floor=0.05]
