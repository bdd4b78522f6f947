# experiments/map_sizes/map_sizes_visits_256_snr10.yaml (the episodic visit memory, 0.1 per new cell and
# the SNR progress term weighted 10, on the generated 256 x 256 map, 300 episodes, 2 seeds),
# whose softmax at its 0.08 floor reached the target in every one of its last 100 training
# episodes while its argmax never did, with experiments/map_sizes/map_sizes_visits_floor.yaml's
# schedule: the temperature decays 0.985 per episode to a floor of 0.02 (reached at episode
# 260) instead of 0.99 to 0.08. Does training closer to the argmax make the argmax competent
# here too? One run per shard, the two side by side:
#   python train.py --config experiments/map_sizes/map_sizes_visits_256_snr10_floor.yaml   # writes experiments/map_sizes/map_sizes_visits_256_snr10_floor/
study:
  out_dir: experiments/map_sizes/map_sizes_visits_256_snr10_floor
  seeds: [0, 1]
  episodes: 300
  eval_every: 25
  eval_episodes: 4
  launcher: processes
  workers: 2
  shard_runs: 1
  conditions:
    - name: deep_fourier_visits_snr10_floor_256
      config: ../../configs/paper_instrumental.yaml
      overrides: [env.map=generated:256x256:0, env.task.max_steps=4096, env.task.step_penalty=0.1,
                  agent.network.position_octaves=7, env.task.observe_visits=true,
                  env.task.new_cell_reward=0.1, env.task.snr_progress_weight=10,
                  agent.exploration.decay=0.985, agent.exploration.floor=0.02]
