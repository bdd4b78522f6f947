# experiments/generalization/generalization_mixed_floor.yaml (400 generated maps of 16 x 16 to 37 x 25, the
# temperature's floor at 0.02) for twice the paper's budget: 4800 episodes, the temperature
# decaying at 0.9985 per episode so that it reaches its floor at about the same share of
# the budget (episode 2606 of 4800; there 1304 of 2400). At 2400 episodes no variant learned
# the 37 x 25 maps' skill; this asks whether the budget is what is missing. One run per
# shard, two side by side on the 2 cores. Then:
#   python -m pavrl.study.generalization experiments/generalization/generalization_mixed_floor_4800/runs/* \
#       --group seen=generated:37x25:0-9 --group held_out_16=generated:16x16:1000-1019 \
#       --group held_out_37x25=generated:37x25:1000-1009 --group paper=paper \
#       --episodes 4 --out experiments/generalization/generalization_mixed_floor_4800
study:
  out_dir: experiments/generalization/generalization_mixed_floor_4800
  seeds: [0, 1, 2]
  episodes: 4800
  eval_every: 25
  eval_episodes: 4
  shard_runs: 1
  launcher: processes
  workers: 2
  conditions:
    - name: instrumental_floor_4800
      config: ../../configs/generalize_mixed.yaml
      overrides: [agent.exploration.floor=0.02, agent.exploration.decay=0.9985]
