# The paper's tabular agent at the paper's own budget: 2400 episodes per run.
#   python train.py --config experiments/paper_study/tabular_long.yaml
study:
  out_dir: experiments/paper_study/tabular_long
  seeds: [0, 1, 2, 3, 4]
  episodes: 2400
  eval_every: 100
  eval_episodes: 4
  conditions:
    - name: paper_tabular
      config: ../../configs/paper_tabular.yaml
      overrides: ["train.snapshot_episodes=[1, 400, 2400]"]
