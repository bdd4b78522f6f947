# The 128 x 128 recipe that gave a reliable policy there
# (map_sizes_visits_floor_128_buffer_cell005_floor0005.yaml: 0.05 per new cell, the
# temperature's floor at 0.005, 600 episodes; the last checkpoints' target networks' softmax at
# 0.005 localized the target in 93 of 96 episodes) on 256 x 256, with the SNR progress term
# weighted 10 that the 256 x 256 runs needed to come within radio range
# (experiments/map_sizes/map_sizes_visits_256_snr10_floor_buffer.yaml, which it otherwise repeats:
# 200,000 team transitions of replay, decay 0.985 per episode). One run per shard, the two
# side by side:
#   python train.py --config experiments/map_sizes/map_sizes_visits_256_snr10_buffer_cell005_floor0005.yaml   # writes experiments/map_sizes/map_sizes_visits_256_snr10_buffer_cell005_floor0005/
study:
  out_dir: experiments/map_sizes/map_sizes_visits_256_snr10_buffer_cell005_floor0005
  seeds: [0, 1]
  episodes: 600
  eval_every: 25
  eval_episodes: 4
  launcher: processes
  workers: 2
  shard_runs: 1
  conditions:
    - name: deep_fourier_visits_snr10_cell005_floor0005_256_buffer_200k
      config: ../../configs/paper_instrumental.yaml
      overrides: [env.map=generated:256x256:0, env.task.max_steps=4096, env.task.step_penalty=0.1,
                  agent.network.position_octaves=7, env.task.observe_visits=true,
                  env.task.new_cell_reward=0.05, env.task.snr_progress_weight=10,
                  agent.exploration.decay=0.985, agent.exploration.floor=0.005,
                  train.buffer_size=200000]
