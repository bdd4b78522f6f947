# experiments/map_sizes/map_sizes_visits_floor_128_buffer_cell005_floor0005.yaml's runs again, seeds 2 to
# 5, on another session's machine (2026-12-19, Intel Xeon), as the paired control of
# experiments/map_sizes/map_sizes_visits_floor_128_buffer_cell005_floor0005_al09_late.yaml's seeds 2 to
# 5, which ran on the same machine: a run is reproduced bit for bit on one machine, but CPUs
# round float kernels differently, and the seeds of the original (another machine) part from
# these after their first successes. One run per shard, two side by side:
#   python train.py --config experiments/map_sizes/map_sizes_visits_floor_128_buffer_cell005_floor0005_rerun.yaml   # writes experiments/map_sizes/map_sizes_visits_floor_128_buffer_cell005_floor0005_rerun/
study:
  out_dir: experiments/map_sizes/map_sizes_visits_floor_128_buffer_cell005_floor0005_rerun
  seeds: [2, 3, 4, 5]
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
