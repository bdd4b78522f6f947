# experiments/map_sizes/map_sizes_visits_floor_128_buffer_cell005.yaml (128 x 128, the episodic visit
# memory, 0.05 per new cell, 600 episodes, 200,000 team transitions of replay) with the
# temperature's floor at 0.005 instead of 0.02. There the softmax at 0.02 kept the target while
# the argmax looped inside action gaps of 0.013-0.025, which the softmax at 0.02 walks out of;
# on 64 x 64, lowering the floor from 0.08 to 0.02 made the argmax competent. Does a training
# policy closer to the argmax learn values that the argmax can follow? Seeds 0-5, one run
# per shard, two side by side:
#   python train.py --config experiments/map_sizes/map_sizes_visits_floor_128_buffer_cell005_floor0005.yaml   # writes experiments/map_sizes/map_sizes_visits_floor_128_buffer_cell005_floor0005/
study:
  out_dir: experiments/map_sizes/map_sizes_visits_floor_128_buffer_cell005_floor0005
  seeds: [0, 1, 2, 3, 4, 5]
  episodes: 600
  eval_every: 25
  eval_episodes: 4
  launcher: processes
  workers: 2
  shard_runs: 1
  conditions:
    - name: deep_fourier_visits_cell005_floor0005_128_buffer_200k
      config: ../../configs/paper_instrumental.yaml
      overrides: [env.map=generated:128x128:0, env.task.max_steps=2048, env.task.step_penalty=0.1,
                  agent.network.position_octaves=7, env.task.observe_visits=true,
                  env.task.new_cell_reward=0.05, agent.exploration.decay=0.985,
                  agent.exploration.floor=0.005, train.buffer_size=200000]
