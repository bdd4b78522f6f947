# The 128 x 128 recipe of the count-bonus studies (experiments/count_bonus/README.md): the paper's
# condition (i) (configs/paper_instrumental.yaml: Dueling Double DQN, w_P = 0) on the generated
# 128 x 128 map, episodes of at most 2048 steps with a cost of 0.1 per step, 7 octaves of
# Fourier position features, a count bonus of 0.5 fading at 0.995 per episode, and the
# softmax temperature decaying at 0.995 per episode to a floor of 0.02 (reached at episode
# 780). The studies configs/study_count_bonus_floor*_128*.yaml run it and its variants.
env:
  map: generated:128x128:0
  num_envs: 16
  task:
    max_steps: 2048
    step_penalty: 0.1
agent:
  pavlovian:
    weight: 0.0
  network:
    position_octaves: 7
  exploration:
    count_bonus: 0.5
    count_bonus_decay: 0.995
    decay: 0.995
    floor: 0.02
train:
  name: paper_instrumental
  episodes: 900
