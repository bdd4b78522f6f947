# Generalization study: the Pavlovian-instrumental agent and the instrumental-only one, each
# trained on 200 generated 24 x 24 maps (configs/generalize_24.yaml), 3 seeds, all 6 runs in
# one lockstep shard. Then, for the held-out and paper-map table (RESULTS.md):
#   python -m pavrl.study.generalization results/generalization/runs/* \
#       --group seen=generated:24x24:0-9 --group held_out=generated:24x24:1000-1019 \
#       --group paper=paper --episodes 4 --out results/generalization
study:
  out_dir: results/generalization
  seeds: [0, 1, 2]
  eval_every: 50
  eval_episodes: 4
  workers: 1
  conditions:
    - name: pavlovian
      config: generalize_24.yaml
    - name: instrumental
      config: generalize_24.yaml
      overrides: [agent.pavlovian.weight=0.0]
