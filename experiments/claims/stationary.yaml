# Issue 8's `stationary` regime (experiments/claims/README.md): the paper map and reward.
# All four conditions at 20 seeds, in lockstep shards (written when (iii) and (iv) trained
# one run per job: about 2.7 h on the 2 cores by the paper study's per-run times). Criterion: >= 95% of the runs of every condition competent at the final
# evaluation, with the condition's own evaluation policy.
# The study takes more than one session on this machine, so every shard keeps its replay in
# its checkpoint (train.save_buffer=true, learning unchanged; added 2026-12-22, before any
# run): a shard killed at the end of a session resumes exactly in the next.
#   python train.py --config experiments/claims/stationary.yaml   # writes experiments/claims/stationary/
study:
  out_dir: experiments/claims/stationary
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
  eval_every: 20
  eval_episodes: 4
  launcher: processes
  workers: 2
  # A run of (iii) or (iv) with the paper's buffers holds about 1.6 GB of replay: two shards of
  # 6 side by side fit this 24 GiB machine (BENCHMARKS.md, peak memory of a shard).
  lockstep_slots: 6
  conditions:
    - name: paper_instrumental
      config: ../../configs/paper_instrumental.yaml
      overrides: &complete [train.save_buffer=true]
    - name: paper_pavlovian
      config: ../../configs/paper_pavlovian.yaml
      overrides: *complete
    - name: paper_dyna
      config: ../../configs/paper_dyna.yaml
      overrides: *complete
    - name: paper_full
      config: ../../configs/paper_full.yaml
      overrides: *complete
    # The value maps' fixed cues (added 2026-12-22, before any run of this study): (ii) with
    # the paper's fixed cue values; judged by the value-map criterion only.
    - name: paper_pavlovian_fixed
      config: ../../configs/paper_pavlovian_fixed.yaml
      overrides: *complete
