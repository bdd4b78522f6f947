study:
  out_dir: experiments/dyna_oracle/dyna_oracle
  seeds:
  - 0
  - 1
  - 2
  - 3
  - 4
  - 5
  - 6
  - 7
  - 8
  - 9
  conditions:
  - name: no_planning
    config: paper_instrumental.yaml
    overrides:
    - env.map=generated:16x16:0
    - env.task.max_steps=200
    - train.learning_starts=100
  - name: dyna_oracle
    config: paper_instrumental.yaml
    overrides:
    - env.map=generated:16x16:0
    - env.task.max_steps=200
    - train.learning_starts=100
    - agent.dyna.enabled=true
    - agent.dyna.model=oracle
    - agent.dyna.warmup_steps=100
  - name: dyna_learned
    config: paper_dyna.yaml
    overrides:
    - env.map=generated:16x16:0
    - env.task.max_steps=200
    - train.learning_starts=100
    - agent.dyna.warmup_steps=100
  - name: more_replay
    config: paper_instrumental.yaml
    overrides:
    - env.map=generated:16x16:0
    - env.task.max_steps=200
    - train.learning_starts=100
    - train.updates_per_step=2.5
  - name: dyna_oracle_backups
    config: paper_instrumental.yaml
    overrides:
    - env.map=generated:16x16:0
    - env.task.max_steps=200
    - train.learning_starts=100
    - agent.dyna.enabled=true
    - agent.dyna.model=oracle
    - agent.dyna.warmup_steps=100
    - agent.dyna.planning_updates=2.0
  - name: dyna_learned_backups
    config: paper_dyna.yaml
    overrides:
    - env.map=generated:16x16:0
    - env.task.max_steps=200
    - train.learning_starts=100
    - agent.dyna.warmup_steps=100
    - agent.dyna.planning_updates=2.0
  episodes: 300
  eval_every: 10
  eval_episodes: 4
  competent_success: 0.9
  threads: 1
  smoothing_window: 10
  bootstrap_resamples: 2000
