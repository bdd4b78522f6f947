study:
  out_dir: experiments/generalization/generalization_mixed_visits
  seeds:
  - 0
  - 1
  - 2
  conditions:
  - name: visits
    config: generalize_mixed.yaml
    overrides:
    - agent.exploration.floor=0.02
    - env.task.observe_visits=true
  - name: visits_new_cell_005
    config: generalize_mixed.yaml
    overrides:
    - agent.exploration.floor=0.02
    - env.task.observe_visits=true
    - env.task.new_cell_reward=0.05
  episodes: null
  eval_every: 25
  eval_episodes: 4
  competent_success: 0.9
  threads: 1
  launcher: processes
  workers: 2
  ray_address: ''
  ray_retries: 2
  lockstep: true
  lockstep_slots: 16
  shard_runs: 3
  smoothing_window: 10
  bootstrap_resamples: 2000
