# The 4x-replay probe of configs/study_count_bonus_floor_128_probes.yaml (seed 0 there:
# 0 successes in the baseline's last 50 training episodes, 40 with 200,000 team
# transitions of replay) on seeds 1 and 2, the two one-run shards side by side:
#   python train.py --config configs/study_count_bonus_floor_128_buffer.yaml   # writes results/count_bonus_floor_128_buffer/
study:
  out_dir: results/count_bonus_floor_128_buffer
  seeds: [1, 2]
  episodes: 900
  eval_every: 25
  eval_episodes: 4
  shard_runs: 1
  launcher: processes
  workers: 2
  conditions:
    - name: deep_fourier_bonus_05_decay_128_floor002_buffer_200k
      config: paper_instrumental.yaml
      overrides: [env.map=generated:128x128:0, env.task.max_steps=2048, env.task.step_penalty=0.1,
                  agent.network.position_octaves=7, agent.exploration.count_bonus=0.5,
                  agent.exploration.count_bonus_decay=0.995, agent.exploration.decay=0.995,
                  agent.exploration.floor=0.02, train.buffer_size=200000]
