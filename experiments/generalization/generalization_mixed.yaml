# Generalization study over map sizes: the instrumental deep agent trained on 400 generated
# maps of sizes 16 x 16 to 37 x 25 (configs/generalize_mixed.yaml), 3 seeds in one lockstep
# shard, the paper's 2400 episodes each. Then, for the held-out and paper-map table
# (experiments/generalization/README.md):
#   python -m pavrl.study.generalization experiments/generalization/generalization_mixed/runs/* \
#       --group seen=generated:37x25:0-9 --group held_out_16=generated:16x16:1000-1019 \
#       --group held_out_37x25=generated:37x25:1000-1009 --group paper=paper \
#       --episodes 4 --out experiments/generalization/generalization_mixed
study:
  out_dir: experiments/generalization/generalization_mixed
  seeds: [0, 1, 2]
  eval_every: 25
  eval_episodes: 4
  workers: 1
  conditions:
    - name: instrumental
      config: ../../configs/generalize_mixed.yaml
