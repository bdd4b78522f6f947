# experiments/count_bonus/count_bonus.yaml's best 64 x 64 condition (count bonus 0.5), whose training
# successes were still rising at 300 episodes (3-4, 6-13, 11-24 per 50 episodes from
# episode 150 on), with twice the budget, next to the tabular agent at the same budget
# (experiments/map_sizes/map_sizes.yaml's tabular_64):
#   python train.py --config experiments/count_bonus/count_bonus_long.yaml   # writes experiments/count_bonus/count_bonus_long/
study:
  out_dir: experiments/count_bonus/count_bonus_long
  seeds: [0, 1]
  episodes: 600
  eval_every: 25
  eval_episodes: 4
  # The deep pair as one lockstep shard, the tabular runs (one job each) beside it.
  launcher: processes
  workers: 2
  shard_runs: 2
  conditions:
    - name: deep_fourier_bonus_05_64
      config: ../../configs/paper_instrumental.yaml
      overrides: [env.map=generated:64x64:0, env.task.max_steps=1024, env.task.step_penalty=0.1,
                  agent.network.position_octaves=7, agent.exploration.count_bonus=0.5]
    - name: tabular_64
      config: ../../configs/paper_tabular.yaml
      overrides: [env.map=generated:64x64:0, env.task.max_steps=1024, env.task.step_penalty=0.1,
                  agent.exploration.decay=0.99, agent.tabular.lr_decay=0.99]
    # The 128 x 128 map at the same doubled budget (no success in 300 episodes with the bonus;
    # the tabular agent's 8-22% of its last 300-budget episodes).
    - name: deep_fourier_bonus_05_128
      config: ../../configs/paper_instrumental.yaml
      overrides: [env.map=generated:128x128:0, env.task.max_steps=2048, env.task.step_penalty=0.1,
                  agent.network.position_octaves=7, agent.exploration.count_bonus=0.5]
    - name: tabular_128
      config: ../../configs/paper_tabular.yaml
      overrides: [env.map=generated:128x128:0, env.task.max_steps=2048, env.task.step_penalty=0.1,
                  agent.exploration.decay=0.99, agent.tabular.lr_decay=0.99]
