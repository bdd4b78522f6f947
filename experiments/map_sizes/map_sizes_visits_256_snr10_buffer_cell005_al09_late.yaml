# experiments/map_sizes/map_sizes_visits_256_snr10_buffer_cell005.yaml (256 x 256, visit memory, SNR
# term x 10, 0.05 per new cell, floor 0.02, 4x replay, 600 episodes) with advantage learning at
# alpha 0.9 from episode 300, as on 128 x 128 (..._128_buffer_cell005_floor0005_al09_late.yaml).
# There the control's sampled policy succeeded (target network's softmax at 0.02: 13-15 of 16)
# and its argmax did not (3 of 16). Until its first update after episode 300 a run is that
# control's bit for bit on the same machine. One run per shard, two side by side (seeds 0 and 1
# first, 2 and 3 added after, then 4 and 5, then 6 and 7):
#   python train.py --config experiments/map_sizes/map_sizes_visits_256_snr10_buffer_cell005_al09_late.yaml   # writes experiments/map_sizes/map_sizes_visits_256_snr10_buffer_cell005_al09_late/
study:
  out_dir: experiments/map_sizes/map_sizes_visits_256_snr10_buffer_cell005_al09_late
  seeds: [0, 1, 2, 3, 4, 5, 6, 7]
  episodes: 600
  eval_every: 25
  eval_episodes: 4
  launcher: processes
  workers: 2
  shard_runs: 1
  conditions:
    - name: deep_fourier_visits_snr10_cell005_256_buffer_200k_al09_from300
      config: ../../configs/paper_instrumental.yaml
      overrides: [env.map=generated:256x256:0, env.task.max_steps=4096, env.task.step_penalty=0.1,
                  agent.network.position_octaves=7, env.task.observe_visits=true,
                  env.task.new_cell_reward=0.05, env.task.snr_progress_weight=10,
                  agent.exploration.decay=0.985, agent.exploration.floor=0.02,
                  train.buffer_size=200000,
                  agent.dqn.advantage_learning=0.9, agent.dqn.advantage_learning_start=300]
