# Does a count-based exploration bonus let the deep agent find the target where it did not
# (experiments/map_sizes/map_sizes.yaml: on the 64 x 64 map no deep variant reaches it, while the
# tabular agent does from episode 113)? The same map, budget, reward and agent as that
# study's deep_fourier_64 (condition (i) with 7 octaves of Fourier features of the
# position), plus agent.exploration.count_bonus = beta: each agent's replayed reward gains
# beta / sqrt(N), N the team's visits so far of the cell it arrived in.
#   python train.py --config experiments/count_bonus/count_bonus.yaml       # writes experiments/count_bonus/count_bonus/
study:
  out_dir: experiments/count_bonus/count_bonus
  seeds: [0, 1]
  episodes: 300
  eval_every: 25
  eval_episodes: 4
  # Two lockstep shards side by side, each a condition's 2 seeds.
  launcher: processes
  workers: 2
  shard_runs: 2
  conditions:
    - name: deep_fourier_bonus_01_64
      config: ../../configs/paper_instrumental.yaml
      overrides: [env.map=generated:64x64:0, env.task.max_steps=1024, env.task.step_penalty=0.1,
                  agent.network.position_octaves=7, agent.exploration.count_bonus=0.1]
    - name: deep_fourier_bonus_05_64
      config: ../../configs/paper_instrumental.yaml
      overrides: [env.map=generated:64x64:0, env.task.max_steps=1024, env.task.step_penalty=0.1,
                  agent.network.position_octaves=7, agent.exploration.count_bonus=0.5]
    - name: deep_fourier_bonus_2_64
      config: ../../configs/paper_instrumental.yaml
      overrides: [env.map=generated:64x64:0, env.task.max_steps=1024, env.task.step_penalty=0.1,
                  agent.network.position_octaves=7, agent.exploration.count_bonus=2.0]
    # The 128 x 128 map, where the tabular agent reaches the target in 8-22% of its last
    # episodes and no deep agent without the bonus ever does.
    - name: deep_fourier_bonus_05_128
      config: ../../configs/paper_instrumental.yaml
      overrides: [env.map=generated:128x128:0, env.task.max_steps=2048, env.task.step_penalty=0.1,
                  agent.network.position_octaves=7, agent.exploration.count_bonus=0.5]
