# The paper's own agent, tabular: Q-learning and a Pavlovian critic over each agent's true
# cell, Dyna-Q with 4 planning steps, softmax with the paper's schedules (section "Learning
# Parameters and Reward Structure"): alpha 0.55 -> 0.08 with decay 0.999, gamma 0.99,
# temperature 1 -> 0.08 with decay 0.999 per episode. The baseline the deep agent must match.
env:
  map: paper
  num_envs: 16
agent:
  kind: tabular
  tabular:
    lr_start: 0.55
    lr_decay: 0.999
    lr_floor: 0.08
    planning_steps: 4
  dqn:
    gamma: 0.99
  exploration:
    start: 1.0
    decay: 0.999
    floor: 0.08
  pavlovian:
    weight: 1.0
    cues:
      mode: learned
train:
  name: paper_tabular
  episodes: 300
