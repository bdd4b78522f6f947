study:
  out_dir: experiments/paper_study/tabular_long
  seeds:
  - 0
  - 1
  - 2
  - 3
  - 4
  conditions:
  - name: paper_tabular
    config: paper_tabular.yaml
    overrides:
    - train.snapshot_episodes=[1, 400, 2400]
  episodes: 2400
  eval_every: 100
  eval_episodes: 4
  competent_success: 0.9
  threads: 1
  smoothing_window: 10
  bootstrap_resamples: 2000
