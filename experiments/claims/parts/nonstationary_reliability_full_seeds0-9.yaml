# Part 2 of 3 of nonstationary_reliability.yaml (issue 8's `nonstationary` regime, attempt 4):
# its (iv), seeds 0-9 (about 1.5 h of this machine's 2 cores; see
# nonstationary_reliability_instrumental.yaml for why the study runs in parts).
#   python train.py --config experiments/claims/parts/nonstationary_reliability_full_seeds0-9.yaml
extends: ../nonstationary_reliability.yaml
study:
  out_dir: experiments/claims/parts/nonstationary_reliability_full_seeds0-9
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
  conditions: [paper_full]
