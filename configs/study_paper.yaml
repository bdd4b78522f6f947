# The paper's Monte Carlo study on the paper map: its four conditions x seeds.
#   python train.py --config configs/study_paper.yaml
# Runs go to <out_dir>/runs/<condition>_seed<seed>/; the merged metrics, summary.md and the
# figures to <out_dir>. A killed study resumes where it stopped. The paper ran 60 seeds x
# 2400 episodes; this is the scale that fits about an hour of this repo's 2-core machine.
study:
  out_dir: results/paper_study
  seeds: [0, 1, 2, 3, 4]
  eval_every: 20
  eval_episodes: 4
  conditions:
    - name: paper_instrumental  # (i) model-free instrumental learning only
      config: paper_instrumental.yaml
    - name: paper_pavlovian  # (ii) plus the Pavlovian bias with learned cue values
      config: paper_pavlovian.yaml
    - name: paper_dyna  # (iii) instrumental with the learned model and Dyna planning
      config: paper_dyna.yaml
    - name: paper_full  # (iv) Pavlovian, model-free and model-based with arbitration
      config: paper_full.yaml
