# Does planning with a perfect model need fewer real steps than no planning?
#   python train.py --config experiments/dyna_oracle/dyna_oracle.yaml
# On a small generated map (16 x 16, oracle bound 9 team steps): model-free DQN alone;
# Dyna through the env's exact simulator (agent.dyna.model = oracle) and through the learned
# model ensemble, first with imagined transitions only mixed into the usual updates, then
# with Dyna-Q's planning backups (2 extra updates per real step on imagined batches); and,
# as the control for those extra updates, model-free DQN with as many updates on real replay.
study:
  out_dir: experiments/dyna_oracle/dyna_oracle
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
  episodes: 300
  eval_every: 10
  eval_episodes: 4
  conditions:
    - name: no_planning
      config: ../../configs/paper_instrumental.yaml
      overrides: [env.map=generated:16x16:0, env.task.max_steps=200, train.learning_starts=100]
    - name: dyna_oracle
      config: ../../configs/paper_instrumental.yaml
      overrides:
        [env.map=generated:16x16:0, env.task.max_steps=200, train.learning_starts=100,
         agent.dyna.enabled=true, agent.dyna.model=oracle, agent.dyna.warmup_steps=100]
    - name: dyna_learned
      config: ../../configs/paper_dyna.yaml
      overrides:
        [env.map=generated:16x16:0, env.task.max_steps=200, train.learning_starts=100,
         agent.dyna.warmup_steps=100]
    - name: more_replay
      config: ../../configs/paper_instrumental.yaml
      overrides:
        [env.map=generated:16x16:0, env.task.max_steps=200, train.learning_starts=100,
         train.updates_per_step=2.5]
    - name: dyna_oracle_backups
      config: ../../configs/paper_instrumental.yaml
      overrides:
        [env.map=generated:16x16:0, env.task.max_steps=200, train.learning_starts=100,
         agent.dyna.enabled=true, agent.dyna.model=oracle, agent.dyna.warmup_steps=100,
         agent.dyna.planning_updates=2.0]
    - name: dyna_learned_backups
      config: ../../configs/paper_dyna.yaml
      overrides:
        [env.map=generated:16x16:0, env.task.max_steps=200, train.learning_starts=100,
         agent.dyna.warmup_steps=100, agent.dyna.planning_updates=2.0]
