# Part 5 of 7 of nonstationary_reliability.yaml (issue 8's `nonstationary` regime, attempt 4):
# its (iv) paper_full, seeds 15-19. A study runs in parts that each fit one session of this
# machine, whose run folders may not survive to the next; each part's runs.csv is
# committed as it finishes, and criteria.py reads the parts with the study's own. The
# same runs as the whole study's (measured times: ../README.md).
#   python train.py --config experiments/claims/parts/nonstationary_reliability_full_seeds15-19.yaml
extends: ../nonstationary_reliability.yaml
study:
  out_dir: experiments/claims/parts/nonstationary_reliability_full_seeds15-19
  seeds: [15, 16, 17, 18, 19]
  conditions: [paper_full]
  # One lockstep shard of 5 (not 3 and 2 on two workers): two parts side by side fill the
  # 2 cores with the fewer, fuller shards. Shards do not change a run's result.
  workers: 1
