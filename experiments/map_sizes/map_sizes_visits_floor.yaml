# experiments/map_sizes/map_sizes_visits.yaml (the episodic visit memory and 0.1 per new cell, on
# condition (i) with Fourier position features, a cost of 0.1 per step, 300 episodes of at
# most 16 x the side, 2 seeds) with a faster temperature decay to a lower floor (0.985 per
# episode to 0.02, reached at episode 260, instead of 0.99 to 0.08, reached at 250). With the
# memory the softmax policy at its 0.08 floor reaches the target in 78-84% of its last
# 64 x 64 episodes and at 0.01 in 15-16 of 16, but its argmax is competent nowhere above
# 32 x 32: does training closer to the argmax make the argmax competent?
#   python train.py --config experiments/map_sizes/map_sizes_visits_floor.yaml   # writes experiments/map_sizes/map_sizes_visits_floor/
study:
  out_dir: experiments/map_sizes/map_sizes_visits_floor
  seeds: [0, 1]
  episodes: 300
  eval_every: 25
  eval_episodes: 4
  launcher: processes
  workers: 2
  shard_runs: 2
  conditions:
    - name: deep_fourier_visits_floor_64
      config: ../../configs/paper_instrumental.yaml
      overrides: [env.map=generated:64x64:0, env.task.max_steps=1024, env.task.step_penalty=0.1,
                  agent.network.position_octaves=7, env.task.observe_visits=true,
                  env.task.new_cell_reward=0.1, agent.exploration.decay=0.985,
                  agent.exploration.floor=0.02]
    - name: deep_fourier_visits_floor_128
      config: ../../configs/paper_instrumental.yaml
      overrides: [env.map=generated:128x128:0, env.task.max_steps=2048, env.task.step_penalty=0.1,
                  agent.network.position_octaves=7, env.task.observe_visits=true,
                  env.task.new_cell_reward=0.1, agent.exploration.decay=0.985,
                  agent.exploration.floor=0.02]
