# experiments/map_sizes/map_sizes_visits_floor_128_buffer.yaml (128 x 128, the episodic visit memory, the
# temperature decaying 0.985 per episode to a floor of 0.02, 600 episodes, 200,000 team
# transitions of replay) with 0.05 per new cell instead of 0.1. There, with 0.1, a new cell pays
# back the step's cost of 0.1, and seed 0's team ended its episodes 88-122 m from the target
# (median final PEB) while its return rose and its successes fell: does a new-cell reward that
# leaves each step a cost keep the successes? Seeds 0 and 1, one run per shard, side by side:
#   python train.py --config experiments/map_sizes/map_sizes_visits_floor_128_buffer_cell005.yaml   # writes experiments/map_sizes/map_sizes_visits_floor_128_buffer_cell005/
study:
  out_dir: experiments/map_sizes/map_sizes_visits_floor_128_buffer_cell005
  seeds: [0, 1]
  episodes: 600
  eval_every: 25
  eval_episodes: 4
  launcher: processes
  workers: 2
  shard_runs: 1
  conditions:
    - name: deep_fourier_visits_cell005_floor_128_buffer_200k
      config: ../../configs/paper_instrumental.yaml
      overrides: [env.map=generated:128x128:0, env.task.max_steps=2048, env.task.step_penalty=0.1,
                  agent.network.position_octaves=7, env.task.observe_visits=true,
                  env.task.new_cell_reward=0.05, agent.exploration.decay=0.985,
                  agent.exploration.floor=0.02, train.buffer_size=200000]
