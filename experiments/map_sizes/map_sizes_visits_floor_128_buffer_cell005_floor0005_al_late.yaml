# experiments/map_sizes/map_sizes_visits_floor_128_buffer_cell005_floor0005.yaml (128 x 128, the episodic
# visit memory, 0.05 per new cell, the temperature decaying 0.985 per episode to a floor of 0.005,
# 600 episodes, 200,000 team transitions of replay) with advantage learning switched on at
# episode 300, once the softmax finds the target (its first successes came at episodes 225-241
# in these seeds). From the first update, alpha 0.9 kept the runs from ever reaching the target
# (experiments/map_sizes/map_sizes_visits_floor_128_buffer_cell005_al.yaml); does it widen the argmax's
# action gaps once the values lead somewhere? alpha 0.9 (Bellemare et al.'s) and 0.5, seeds 0 and
# 1 (whose last checkpoints' target-network argmax succeeded in 3 and 7 of 16 episodes without
# it). Up to episode 300 the runs are those of that study. One run per shard, two side by side:
#   python train.py --config experiments/map_sizes/map_sizes_visits_floor_128_buffer_cell005_floor0005_al_late.yaml   # writes experiments/map_sizes/map_sizes_visits_floor_128_buffer_cell005_floor0005_al_late/
study:
  out_dir: experiments/map_sizes/map_sizes_visits_floor_128_buffer_cell005_floor0005_al_late
  seeds: [0, 1]
  episodes: 600
  eval_every: 25
  eval_episodes: 4
  launcher: processes
  workers: 2
  shard_runs: 1
  conditions:
    - name: deep_fourier_visits_cell005_floor0005_128_buffer_200k_al09_from300
      config: ../../configs/paper_instrumental.yaml
      overrides: [env.map=generated:128x128:0, env.task.max_steps=2048, env.task.step_penalty=0.1,
                  agent.network.position_octaves=7, env.task.observe_visits=true,
                  env.task.new_cell_reward=0.05, agent.exploration.decay=0.985,
                  agent.exploration.floor=0.005, train.buffer_size=200000,
                  agent.dqn.advantage_learning=0.9, agent.dqn.advantage_learning_start=300]
    - name: deep_fourier_visits_cell005_floor0005_128_buffer_200k_al05_from300
      config: ../../configs/paper_instrumental.yaml
      overrides: [env.map=generated:128x128:0, env.task.max_steps=2048, env.task.step_penalty=0.1,
                  agent.network.position_octaves=7, env.task.observe_visits=true,
                  env.task.new_cell_reward=0.05, agent.exploration.decay=0.985,
                  agent.exploration.floor=0.005, train.buffer_size=200000,
                  agent.dqn.advantage_learning=0.5, agent.dqn.advantage_learning_start=300]
