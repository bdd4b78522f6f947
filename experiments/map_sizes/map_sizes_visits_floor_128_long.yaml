# experiments/map_sizes/map_sizes_visits_floor.yaml's 128 x 128 condition (the episodic visit memory and
# 0.1 per new cell, the temperature decaying 0.985 per episode to a floor of 0.02, condition
# (i) with Fourier position features, a cost of 0.1 per step, 2 seeds) for 600 episodes instead
# of 300: at 300 its greedy evaluations had just come within radio range (final PEB 76 and
# 13 m) and its softmax succeeded in 30% and 46% of the last 50 episodes. Is the argmax
# competent with twice the budget? One run per shard, the two side by side:
#   python train.py --config experiments/map_sizes/map_sizes_visits_floor_128_long.yaml   # writes experiments/map_sizes/map_sizes_visits_floor_128_long/
study:
  out_dir: experiments/map_sizes/map_sizes_visits_floor_128_long
  seeds: [0, 1]
  episodes: 600
  eval_every: 25
  eval_episodes: 4
  launcher: processes
  workers: 2
  shard_runs: 1
  conditions:
    - name: deep_fourier_visits_floor_128_long
      config: ../../configs/paper_instrumental.yaml
      overrides: [env.map=generated:128x128:0, env.task.max_steps=2048, env.task.step_penalty=0.1,
                  agent.network.position_octaves=7, env.task.observe_visits=true,
                  env.task.new_cell_reward=0.1, agent.exploration.decay=0.985,
                  agent.exploration.floor=0.02]
