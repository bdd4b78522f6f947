# experiments/map_sizes/map_sizes_visits.yaml's deep agent (the episodic visit memory and 0.1 for each
# cell new to the team this episode, on condition (i) with Fourier position features, a cost
# of 0.1 per step, 300 episodes of at most 16 x the side) on the generated 256 x 256 map,
# where no agent, deep or tabular, came within radio range of the target in 300 episodes
# (experiments/map_sizes/map_sizes_256.yaml) or, with the 128 x 128 recipe, in 900
# (experiments/count_bonus/count_bonus_256_snr_shaping.yaml). 2 seeds, one run per shard, the two side
# by side:
#   python train.py --config experiments/map_sizes/map_sizes_visits_256.yaml   # writes experiments/map_sizes/map_sizes_visits_256/
study:
  out_dir: experiments/map_sizes/map_sizes_visits_256
  seeds: [0, 1]
  episodes: 300
  eval_every: 25
  eval_episodes: 4
  launcher: processes
  workers: 2
  shard_runs: 1
  conditions:
    - name: deep_fourier_visits_256
      config: ../../configs/paper_instrumental.yaml
      overrides: [env.map=generated:256x256:0, env.task.max_steps=4096, env.task.step_penalty=0.1,
                  agent.network.position_octaves=7, env.task.observe_visits=true,
                  env.task.new_cell_reward=0.1]
