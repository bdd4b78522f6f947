# The size study's deep agent (experiments/map_sizes/map_sizes.yaml: condition (i) with 7 octaves of
# Fourier position features, 300 episodes of at most 16 x the side, a cost of 0.1 per
# step, 2 seeds) with the episodic visit memory: the patch's fifth channel marks the cells
# the team has stood on this episode (env.task.observe_visits), and entering a cell new to
# the team this episode pays 0.1 (env.task.new_cell_reward), so a new cell costs nothing
# and a revisited one the step's 0.1. On 64 x 64 and 128 x 128 the deep agent without it
# never found the target in 300 episodes, and the tabular agent did on 64 x 64.
#   python train.py --config experiments/map_sizes/map_sizes_visits.yaml   # writes experiments/map_sizes/map_sizes_visits/
study:
  out_dir: experiments/map_sizes/map_sizes_visits
  seeds: [0, 1]
  episodes: 300
  eval_every: 25
  eval_episodes: 4
  launcher: processes
  workers: 2
  shard_runs: 2
  conditions:
    - name: deep_fourier_visits_64
      config: ../../configs/paper_instrumental.yaml
      overrides: [env.map=generated:64x64:0, env.task.max_steps=1024, env.task.step_penalty=0.1,
                  agent.network.position_octaves=7, env.task.observe_visits=true,
                  env.task.new_cell_reward=0.1]
    - name: deep_fourier_visits_128
      config: ../../configs/paper_instrumental.yaml
      overrides: [env.map=generated:128x128:0, env.task.max_steps=2048, env.task.step_penalty=0.1,
                  agent.network.position_octaves=7, env.task.observe_visits=true,
                  env.task.new_cell_reward=0.1]
