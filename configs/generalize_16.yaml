# Generalization over maps: one deep agent trained on 200 generated 24 x 24 maps, each env
# drawing a new map at every reset (env.train_maps), its best checkpoint chosen by greedy
# success on a held-out validation map (env.map, seed 999). Evaluate it on maps it never
# saw, generated ones and the paper map (37 x 25, a size it never saw either):
#   python -m pavrl.study.generalization RUN_DIR --group held_out=generated:24x24:1000-1019 \
#       --group paper=paper --out results/generalization
# No tabular agent can do this: its tables are over one map's cells (refused).
env:
  map: generated:24x24:999
  train_maps: ["generated:24x24:0-199"]
  num_envs: 16
  task:
    max_steps: 300
agent:
  pavlovian:
    weight: 1.0
    cues:
      mode: learned
  exploration:
    decay: 0.998
train:
  name: generalize_24
  episodes: 1500
  checkpoint_every: 50
  eval_episodes: 4
