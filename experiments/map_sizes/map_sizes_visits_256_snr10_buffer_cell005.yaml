# experiments/map_sizes/map_sizes_visits_256_snr10_buffer_cell005_floor0005.yaml with the temperature's
# floor at 0.02 instead of 0.005: the control for it. There the training success peaked at
# 96-98% of 50 episodes and fell to 62-66% in the last 50, and the last checkpoints' target
# networks succeeded in 1 and 8 of 16 episodes at 0.005 but 13 and 13 at 0.02. Does the
# decline come from training at the lower floor? One run per shard, the two side by side:
#   python train.py --config experiments/map_sizes/map_sizes_visits_256_snr10_buffer_cell005.yaml   # writes experiments/map_sizes/map_sizes_visits_256_snr10_buffer_cell005/
study:
  out_dir: experiments/map_sizes/map_sizes_visits_256_snr10_buffer_cell005
  seeds: [0, 1]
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
