# Generalization study at the paper map's size: the instrumental deep agent trained on 200
# generated 37 x 25 maps (configs/generalize_37x25.yaml), 3 seeds in one lockstep shard,
# 1500 episodes each. Then, for the held-out and paper-map table (experiments/generalization/README.md):
#   python -m pavrl.study.generalization experiments/generalization/generalization_37x25/runs/* \
#       --group seen=generated:37x25:0-9 --group held_out=generated:37x25:1000-1019 \
#       --group paper=paper --episodes 4 --out experiments/generalization/generalization_37x25
study:
  out_dir: experiments/generalization/generalization_37x25
  seeds: [0, 1, 2]
  eval_every: 25
  eval_episodes: 4
  workers: 1
  conditions:
    - name: instrumental
      config: ../../configs/generalize_37x25.yaml
