# experiments/map_sizes/map_sizes_visits.yaml (the episodic visit memory and 0.1 per new cell, on
# condition (i) with Fourier position features, a cost of 0.1 per step, 300 episodes of at
# most 16 x the side, 2 seeds) with the SNR progress term weighted 10, the combination whose
# softmax reached the target in every late episode on 256 x 256
# (experiments/map_sizes/map_sizes_visits_256_snr10.yaml): is its argmax competent on 64 x 64 and
# 128 x 128, where the memory alone gave a competent softmax but no competent argmax?
#   python train.py --config experiments/map_sizes/map_sizes_visits_snr10.yaml   # writes experiments/map_sizes/map_sizes_visits_snr10/
study:
  out_dir: experiments/map_sizes/map_sizes_visits_snr10
  seeds: [0, 1]
  episodes: 300
  eval_every: 25
  eval_episodes: 4
  launcher: processes
  workers: 2
  shard_runs: 2
  conditions:
    - name: deep_fourier_visits_snr10_64
      config: ../../configs/paper_instrumental.yaml
      overrides: [env.map=generated:64x64:0, env.task.max_steps=1024, env.task.step_penalty=0.1,
                  agent.network.position_octaves=7, env.task.observe_visits=true,
                  env.task.new_cell_reward=0.1, env.task.snr_progress_weight=10]
    - name: deep_fourier_visits_snr10_128
      config: ../../configs/paper_instrumental.yaml
      overrides: [env.map=generated:128x128:0, env.task.max_steps=2048, env.task.step_penalty=0.1,
                  agent.network.position_octaves=7, env.task.observe_visits=true,
                  env.task.new_cell_reward=0.1, env.task.snr_progress_weight=10]
