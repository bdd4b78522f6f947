# Generalization study: the deep agent trained on 200 generated 16 x 16 maps
# (configs/generalize_16.yaml), instrumental (condition (i)) and Pavlovian-instrumental
# (condition (ii): w_P = 1, cue values learned), 3 seeds each in one lockstep shard per
# condition; 1500 episodes each. Then, for the held-out and paper-map table (experiments/generalization/README.md):
#   python -m pavrl.study.generalization experiments/generalization/generalization/runs/instrumental_* \
#       --group seen=generated:16x16:0-9 --group held_out=generated:16x16:1000-1019 \
#       --group paper=paper --episodes 4 --out experiments/generalization/generalization
# (and the same with runs/pavlovian_* and --out experiments/generalization/generalization/pavlovian).
study:
  out_dir: experiments/generalization/generalization
  seeds: [0, 1, 2]
  eval_every: 25
  eval_episodes: 4
  workers: 1
  conditions:
    - name: instrumental
      config: ../../configs/generalize_16.yaml
    - name: pavlovian
      config: ../../configs/generalize_16.yaml
      overrides: [agent.pavlovian.weight=1.0, agent.pavlovian.cues.mode=learned]
