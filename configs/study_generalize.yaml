# Generalization study: the instrumental deep agent trained on 200 generated 16 x 16 maps
# (configs/generalize_16.yaml), 3 seeds in one lockstep shard; 1500 episodes each (the CPU
# budget of one session: the Pavlovian bias costs 3x per step, so it is left for later).
# Then, for the held-out and paper-map table (RESULTS.md):
#   python -m pavrl.study.generalization results/generalization/runs/* \
#       --group seen=generated:16x16:0-9 --group held_out=generated:16x16:1000-1019 \
#       --group paper=paper --episodes 4 --out results/generalization
study:
  out_dir: results/generalization
  seeds: [0, 1, 2]
  eval_every: 25
  eval_episodes: 4
  workers: 1
  conditions:
    - name: instrumental
      config: generalize_16.yaml
