# experiments/map_sizes/map_sizes_visits_floor_128_buffer_cell005.yaml (128 x 128, the episodic visit
# memory, 0.05 per new cell, the temperature decaying 0.985 per episode to a floor of 0.02, 600
# episodes, 200,000 team transitions of replay) with advantage learning (alpha 0.9). There the
# softmax at 0.02 kept the target (96-98% of the last 50 episodes) while the argmax looped: in
# the loops its top two actions were 0.002-0.011 apart (0.03 in the first 100 steps), inside the
# network's error. Does widening the gaps make the argmax competent? Seeds 0 and 1, one run per
# shard, side by side:
#   python train.py --config experiments/map_sizes/map_sizes_visits_floor_128_buffer_cell005_al.yaml   # writes experiments/map_sizes/map_sizes_visits_floor_128_buffer_cell005_al/
study:
  out_dir: experiments/map_sizes/map_sizes_visits_floor_128_buffer_cell005_al
  seeds: [0, 1]
  episodes: 600
  eval_every: 25
  eval_episodes: 4
  launcher: processes
  workers: 2
  shard_runs: 1
  conditions:
    - name: deep_fourier_visits_cell005_floor_128_buffer_200k_al09
      config: ../../configs/paper_instrumental.yaml
      overrides: [env.map=generated:128x128:0, env.task.max_steps=2048, env.task.step_penalty=0.1,
                  agent.network.position_octaves=7, env.task.observe_visits=true,
                  env.task.new_cell_reward=0.05, agent.exploration.decay=0.985,
                  agent.exploration.floor=0.02, train.buffer_size=200000,
                  agent.dqn.advantage_learning=0.9]
