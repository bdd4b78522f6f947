# experiments/map_sizes/map_sizes_visits_256.yaml (the episodic visit memory and 0.1 per new cell, on
# the generated 256 x 256 map, 300 episodes) with the SNR progress term weighted 10, the
# change that made the argmax competent on 128 x 128 (experiments/count_bonus/count_bonus_128_snr_shaping.yaml):
# does a direction for the far cells, with the memory to get round walls, reach the target
# more often? 2 seeds, one run per shard, the two side by side:
#   python train.py --config experiments/map_sizes/map_sizes_visits_256_snr10.yaml   # writes experiments/map_sizes/map_sizes_visits_256_snr10/
study:
  out_dir: experiments/map_sizes/map_sizes_visits_256_snr10
  seeds: [0, 1]
  episodes: 300
  eval_every: 25
  eval_episodes: 4
  launcher: processes
  workers: 2
  shard_runs: 1
  conditions:
    - name: deep_fourier_visits_snr10_256
      config: ../../configs/paper_instrumental.yaml
      overrides: [env.map=generated:256x256:0, env.task.max_steps=4096, env.task.step_penalty=0.1,
                  agent.network.position_octaves=7, env.task.observe_visits=true,
                  env.task.new_cell_reward=0.1, env.task.snr_progress_weight=10]
