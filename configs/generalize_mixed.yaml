# Generalization over map sizes: one deep instrumental agent (condition (i)) trained on 400
# generated maps of four sizes, 100 each of 16 x 16, 24 x 20, 32 x 24 and 37 x 25 (the paper
# map's size), each env drawing a new map of any size at every reset (the engine pads the
# smaller ones with obstacles; the agent sees its position relative to its own map). The
# small maps teach it to reach a target at all, the large ones where targets hide; its
# best checkpoint is chosen by greedy success on a held-out 37 x 25 validation map (seed
# 999). Then evaluated on maps it never saw, generated ones and the paper map:
#   python -m pavrl.study.generalization RUN_DIR --group held_out_16=generated:16x16:1000-1019 \
#       --group held_out_37x25=generated:37x25:1000-1009 --group paper=paper \
#       --out results/generalization_mixed
env:
  map: generated:37x25:999
  train_maps: ["generated:16x16:0-99", "generated:24x20:0-99", "generated:32x24:0-99",
               "generated:37x25:0-99"]
  num_envs: 16
  task:
    max_steps: 400
agent:
  pavlovian:
    weight: 0.0
  exploration:
    decay: 0.997
train:
  name: generalize_mixed
  episodes: 2400
  learning_starts: 100
  checkpoint_every: 25
  eval_episodes: 4
