# Does planning with a perfect model need fewer real steps than no planning?
#   python train.py --config configs/study_dyna_oracle.yaml
# On a small generated map (16 x 16, shortest team path 10 steps): model-free DQN alone,
# with Dyna planning through the env's exact simulator (agent.dyna.model = oracle), and
# with Dyna through the learned model ensemble; the same budgets and seeds.
study:
  out_dir: results/dyna_oracle
  seeds: [0, 1, 2, 3, 4]
  episodes: 300
  eval_every: 10
  eval_episodes: 4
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
