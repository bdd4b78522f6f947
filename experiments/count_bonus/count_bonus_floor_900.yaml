# experiments/count_bonus/count_bonus_floor.yaml's seeds 0 and 1 (the fading count bonus, temperature
# floor 0.02, 64 x 64) trained for 900 episodes instead of 600: does seed 0's greedy policy,
# which loops at 600 where its softmax succeeds, settle with 300 more episodes at the floor?
#   python train.py --config experiments/count_bonus/count_bonus_floor_900.yaml   # writes experiments/count_bonus/count_bonus_floor_900/
study:
  out_dir: experiments/count_bonus/count_bonus_floor_900
  seeds: [0, 1]
  episodes: 900
  eval_every: 25
  eval_episodes: 4
  shard_runs: 2
  conditions:
    - name: deep_fourier_bonus_05_decay_64_floor002
      config: ../../configs/paper_instrumental.yaml
      overrides: [env.map=generated:64x64:0, env.task.max_steps=1024, env.task.step_penalty=0.1,
                  agent.network.position_octaves=7, agent.exploration.count_bonus=0.5,
                  agent.exploration.count_bonus_decay=0.99, agent.exploration.floor=0.02]
