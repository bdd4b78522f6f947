# Part 3 of 3 of nonstationary_reliability.yaml (issue 8's `nonstationary` regime, attempt 4):
# its (iv), seeds 10-19 (about 1.5 h of this machine's 2 cores; see
# nonstationary_reliability_instrumental.yaml for why the study runs in parts).
#   python train.py --config experiments/claims/parts/nonstationary_reliability_full_seeds10-19.yaml
extends: ../nonstationary_reliability.yaml
study:
  out_dir: experiments/claims/parts/nonstationary_reliability_full_seeds10-19
  seeds: [10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
  conditions: [paper_full]
