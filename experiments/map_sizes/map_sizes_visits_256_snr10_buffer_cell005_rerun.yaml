# experiments/map_sizes/map_sizes_visits_256_snr10_buffer_cell005.yaml run again, on the machine that ran
# experiments/map_sizes/map_sizes_visits_256_snr10_buffer_cell005_al09_late.yaml: its paired control.
# Another CPU's float kernels round differently, and runs part after their first successes
# (the advantage-learning runs on this machine first differ from the control folder's at
# episode 145); on one machine the two configs are the same runs until the first update after
# episode 300.
# One run per shard, two side by side (seeds 0 and 1 first, 2 and 3 added after, then 4 and 5,
# then 6 and 7):
#   python train.py --config experiments/map_sizes/map_sizes_visits_256_snr10_buffer_cell005_rerun.yaml   # writes experiments/map_sizes/map_sizes_visits_256_snr10_buffer_cell005_rerun/
study:
  out_dir: experiments/map_sizes/map_sizes_visits_256_snr10_buffer_cell005_rerun
  seeds: [0, 1, 2, 3, 4, 5, 6, 7]
  episodes: 600
  eval_every: 25
  eval_episodes: 4
  launcher: processes
  workers: 2
  shard_runs: 1
  conditions:
    - name: deep_fourier_visits_snr10_cell005_256_buffer_200k
      config: ../../configs/paper_instrumental.yaml
      overrides: [env.map=generated:256x256:0, env.task.max_steps=4096, env.task.step_penalty=0.1,
                  agent.network.position_octaves=7, env.task.observe_visits=true,
                  env.task.new_cell_reward=0.05, env.task.snr_progress_weight=10,
                  agent.exploration.decay=0.985, agent.exploration.floor=0.02,
                  train.buffer_size=200000]
