# The 4x-replay probe of experiments/count_bonus/count_bonus_floor_128_probes.yaml (seed 0 there:
# 0 successes in the baseline's last 50 training episodes, 40 with 200,000 team
# transitions of replay) on seeds 1 and 2, the two one-run shards side by side:
#   python train.py --config experiments/count_bonus/count_bonus_floor_128_buffer.yaml   # writes experiments/count_bonus/count_bonus_floor_128_buffer/
study:
  out_dir: experiments/count_bonus/count_bonus_floor_128_buffer
  seeds: [1, 2]
  episodes: 900
  eval_every: 25
  eval_episodes: 4
  shard_runs: 1
  launcher: processes
  workers: 2
  conditions:
    - name: deep_fourier_bonus_05_decay_128_floor002_buffer_200k
      config: ../../configs/count_bonus_128.yaml
      overrides: [train.buffer_size=200000]
