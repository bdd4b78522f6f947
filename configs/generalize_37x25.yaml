# Generalization to the paper map's size: one deep instrumental agent (condition (i))
# trained on 200 generated 37 x 25 maps (the paper map's size, their own layouts), each env
# drawing a new map at every reset, its best checkpoint chosen by greedy success on a
# held-out validation map (env.map, seed 999). Then evaluated on maps it never saw,
# generated ones and the paper map:
#   python -m pavrl.study.generalization RUN_DIR --group held_out=generated:37x25:1000-1019 \
#       --group paper=paper --out results/generalization_37x25
env:
  map: generated:37x25:999
  train_maps: ["generated:37x25:0-199"]
  num_envs: 16
  task:
    max_steps: 400
agent:
  pavlovian:
    weight: 0.0
  exploration:
    decay: 0.995
train:
  name: generalize_37x25
  episodes: 1500
  learning_starts: 100
  checkpoint_every: 25
  eval_episodes: 4
