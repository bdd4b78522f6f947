# The fading count bonus on the 128 x 128 map (where the constant one never reaches the
# target, experiments/count_bonus/count_bonus_long.yaml), fading more slowly (0.995 per episode:
# 0.22 of beta at episode 300) since the map has 4 times the cells, at the size study's
# budget of 300 episodes:
#   python train.py --config experiments/count_bonus/count_bonus_decay_128.yaml   # writes experiments/count_bonus/count_bonus_decay_128/
study:
  out_dir: experiments/count_bonus/count_bonus_decay_128
  seeds: [0, 1]
  episodes: 300
  eval_every: 25
  eval_episodes: 4
  shard_runs: 2
  conditions:
    - name: deep_fourier_bonus_05_decay_128
      config: ../../configs/paper_instrumental.yaml
      overrides: [env.map=generated:128x128:0, env.task.max_steps=2048, env.task.step_penalty=0.1,
                  agent.network.position_octaves=7, agent.exploration.count_bonus=0.5,
                  agent.exploration.count_bonus_decay=0.995]
