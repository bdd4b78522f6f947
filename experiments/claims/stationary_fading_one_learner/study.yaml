study:
  out_dir: experiments/claims/stationary_fading_one_learner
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
  - 10
  - 11
  - 12
  - 13
  - 14
  - 15
  - 16
  - 17
  - 18
  - 19
  conditions:
  - name: paper_instrumental
    config: ../../configs/paper_instrumental.yaml
    overrides: []
  - name: paper_pavlovian
    config: ../../configs/paper_faithful/paper_pavlovian.yaml
    overrides:
    - agent.pavlovian.fade_fraction=0.5
    - agent.pavlovian.bias_limit=q_spread
    - agent.pavlovian.cues.baseline=state_value
    - agent.pavlovian.cues.learning_fraction=1.0
    - agent.pavlovian.gamma=0.99
  - name: paper_dyna
    config: ../../configs/paper_dyna.yaml
    overrides: []
  - name: paper_full
    config: ../../configs/paper_faithful/paper_full.yaml
    overrides:
    - agent.pavlovian.fade_fraction=0.5
    - agent.pavlovian.bias_limit=q_spread
    - agent.pavlovian.cues.baseline=state_value
    - agent.pavlovian.cues.learning_fraction=1.0
    - agent.pavlovian.gamma=0.99
  episodes: null
  eval_every: 20
  eval_episodes: 4
  competent_success: 0.9
  threads: 1
  progress_seconds: 60.0
  launcher: processes
  workers: 2
  ray_address: ''
  ray_retries: 2
  lockstep: true
  lockstep_slots: 6
  shard_runs: 0
  smoothing_window: 10
  bootstrap_resamples: 2000
