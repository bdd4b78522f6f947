# More seeds of experiments/map_sizes/map_sizes_visits_floor_128_buffer_cell005_floor0005_al_late.yaml's
# first condition (128 x 128, the floor-0.005 recipe with advantage learning at alpha 0.9 from
# episode 300): seeds 2 to 5, so that with seeds 0 and 1 there its seeds meet those of
# experiments/map_sizes/map_sizes_visits_floor_128_buffer_cell005_floor0005.yaml. Up to episode 300 a
# run is that control's bit for bit on the same machine; these ran on another machine than the
# control's (their paired control: ..._floor0005_rerun.yaml). One run per shard, two side by side:
#   python train.py --config experiments/map_sizes/map_sizes_visits_floor_128_buffer_cell005_floor0005_al09_late.yaml   # writes experiments/map_sizes/map_sizes_visits_floor_128_buffer_cell005_floor0005_al09_late/
study:
  out_dir: experiments/map_sizes/map_sizes_visits_floor_128_buffer_cell005_floor0005_al09_late
  seeds: [2, 3, 4, 5]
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
