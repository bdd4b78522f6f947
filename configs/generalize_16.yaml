# Generalization over maps: one deep instrumental agent (condition (i)) trained on 200
# generated 16 x 16 maps, each env drawing a new map at every reset (env.train_maps), its
# best checkpoint chosen by greedy success on a held-out validation map (env.map, seed 999).
# Evaluate it on maps it never saw, generated ones and the paper map (37 x 25, a size it
# never saw either):
#   python -m pavrl.study.generalization RUN_DIR --group held_out=generated:16x16:1000-1019 \
#       --group paper=paper --out results/generalization
# No tabular agent can do this: its tables are over one map's cells (refused).
env:
  map: generated:16x16:999
  train_maps: ["generated:16x16:0-199"]
  num_envs: 16
  task:
    max_steps: 200
agent:
  pavlovian:
    weight: 0.0
  exploration:
    decay: 0.995
train:
  name: generalize_16
  episodes: 1500
  learning_starts: 100
  checkpoint_every: 25
  eval_episodes: 4
