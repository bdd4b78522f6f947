# experiments/map_sizes/map_sizes_visits_256_snr10_floor.yaml (256 x 256, the episodic visit memory and
# 0.1 per new cell, the SNR progress term weighted 10, the temperature decaying 0.985 per
# episode to a floor of 0.02, 300 episodes, 2 seeds) with 4 times the replay, 200,000 team
# transitions instead of 50,000. There seed 1's argmax was competent (16 of 16 greedy episodes
# from its best checkpoint) and seed 0's never came within radio range. One round of 16
# episodes of 4096 steps writes up to 65,536 team transitions, more than the default replay
# holds. One run per shard, the two side by side:
#   python train.py --config experiments/map_sizes/map_sizes_visits_256_snr10_floor_buffer.yaml   # writes experiments/map_sizes/map_sizes_visits_256_snr10_floor_buffer/
study:
  out_dir: experiments/map_sizes/map_sizes_visits_256_snr10_floor_buffer
  seeds: [0, 1]
  episodes: 300
  eval_every: 25
  eval_episodes: 4
  launcher: processes
  workers: 2
  shard_runs: 1
  conditions:
    - name: deep_fourier_visits_snr10_floor_256_buffer_200k
      config: ../../configs/paper_instrumental.yaml
      overrides: [env.map=generated:256x256:0, env.task.max_steps=4096, env.task.step_penalty=0.1,
                  agent.network.position_octaves=7, env.task.observe_visits=true,
                  env.task.new_cell_reward=0.1, env.task.snr_progress_weight=10,
                  agent.exploration.decay=0.985, agent.exploration.floor=0.02,
                  train.buffer_size=200000]
