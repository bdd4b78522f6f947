# experiments/generalization/generalization_mixed_floor.yaml (400 generated maps of 16 x 16 to 37 x 25, the
# paper's 2400 episodes, temperature decay 0.997 to a floor of 0.02) with an episodic memory
# in the observation: the patch's fifth channel marks the cells the team has stood on this
# episode (env.task.observe_visits). The mixed-size agents solve small held-out maps (0.88)
# and few 37 x 25 ones (0.06), where their greedy policies loop: a policy without memory
# cannot tell a cell it has been to from a new one. Two conditions, 3 seeds each, one
# lockstep shard per condition, the two side by side:
#   visits: the memory only;
#   visits_new_cell_005: the memory and a reward of 0.05 for each cell new to the team this
#     episode (env.task.new_cell_reward; at most 0.05 / (1 - 0.99) = 5 discounted, half
#     the success bonus, so reaching the target stays worth more than exploring).
# Then, per condition:
#   python -m pavrl.study.generalization experiments/generalization/generalization_mixed_visits/runs/visits_seed* \
#       --group seen=generated:37x25:0-9 --group held_out_16=generated:16x16:1000-1019 \
#       --group held_out_37x25=generated:37x25:1000-1009 --group paper=paper \
#       --episodes 4 --out experiments/generalization/generalization_mixed_visits/visits
study:
  out_dir: experiments/generalization/generalization_mixed_visits
  seeds: [0, 1, 2]
  eval_every: 25
  eval_episodes: 4
  launcher: processes
  workers: 2
  shard_runs: 3
  conditions:
    - name: visits
      config: ../../configs/generalize_mixed.yaml
      overrides: [agent.exploration.floor=0.02, env.task.observe_visits=true]
    - name: visits_new_cell_005
      config: ../../configs/generalize_mixed.yaml
      overrides: [agent.exploration.floor=0.02, env.task.observe_visits=true, env.task.new_cell_reward=0.05]
