# Part 1 of 7 of nonstationary_reliability.yaml (issue 8's `nonstationary` regime, attempt 4):
# its (i) paper_instrumental, seeds 0-19. A study runs in parts that each fit one session of this
# machine, whose run folders may not survive to the next; each part's runs.csv is
# committed as it finishes, and criteria.py reads the parts with the study's own. The
# same runs as the whole study's (measured times: ../README.md).
#   python train.py --config experiments/claims/parts/nonstationary_reliability_instrumental.yaml
extends: ../nonstationary_reliability.yaml
study:
  out_dir: experiments/claims/parts/nonstationary_reliability_instrumental
  conditions: [paper_instrumental]
