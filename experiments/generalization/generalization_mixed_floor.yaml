# experiments/generalization/generalization_mixed.yaml's agent (400 generated maps of 16 x 16 to 37 x 25, the
# paper's 2400 episodes, temperature decay 0.997) with the softmax temperature's floor at
# 0.02 instead of 0.08 (reached at episode 1304): on 64 x 64 the lower floor made the
# training missions 3x shorter and one run's greedy policy competent to the end
# (experiments/count_bonus/count_bonus_floor.yaml, experiments/count_bonus/README.md). Everything else the same; 3 seeds in
# one lockstep shard. Then:
#   python -m pavrl.study.generalization experiments/generalization/generalization_mixed_floor/runs/* \
#       --group seen=generated:37x25:0-9 --group held_out_16=generated:16x16:1000-1019 \
#       --group held_out_37x25=generated:37x25:1000-1009 --group paper=paper \
#       --episodes 4 --out experiments/generalization/generalization_mixed_floor
study:
  out_dir: experiments/generalization/generalization_mixed_floor
  seeds: [0, 1, 2]
  eval_every: 25
  eval_episodes: 4
  workers: 1
  conditions:
    - name: instrumental_floor
      config: ../../configs/generalize_mixed.yaml
      overrides: [agent.exploration.floor=0.02]
