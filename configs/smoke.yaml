# Tiny budgets for tests and a first look: a few short episodes on the paper map.
env:
  num_envs: 4
  task:
    max_steps: 40
train:
  name: smoke
  episodes: 12
  buffer_size: 2000
  batch_size: 16
  learning_starts: 20
  updates_per_step: 1.0
  checkpoint_every: 4
  eval_episodes: 2
  progress_seconds: 0
