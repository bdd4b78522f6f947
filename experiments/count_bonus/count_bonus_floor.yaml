# experiments/count_bonus/count_bonus_decay.yaml's deep agent on 64 x 64 (the fading count bonus)
# reaches the target in 98-100% of its last training episodes with its softmax policy at
# the temperature floor (0.08), but its greedy policy mostly loops (one of the two runs
# greedily competent, at 2 of 12 evaluations). At tau = 0.08 actions whose Q values differ
# by one step's cost (0.1) are still chosen 29% as often as the best, so the Q values along
# the greedy path need never be right. Here the floor is 0.02 (reached at episode 389 with
# the decay 0.99), everything else the same:
#   python train.py --config experiments/count_bonus/count_bonus_floor.yaml   # writes experiments/count_bonus/count_bonus_floor/
study:
  out_dir: experiments/count_bonus/count_bonus_floor
  seeds: [0, 1, 2, 3]
  episodes: 600
  eval_every: 25
  eval_episodes: 4
  shard_runs: 2
  conditions:
    - name: deep_fourier_bonus_05_decay_64_floor002
      config: ../../configs/paper_instrumental.yaml
      overrides: [env.map=generated:64x64:0, env.task.max_steps=1024, env.task.step_penalty=0.1,
                  agent.network.position_octaves=7, agent.exploration.count_bonus=0.5,
                  agent.exploration.count_bonus_decay=0.99, agent.exploration.floor=0.02]
