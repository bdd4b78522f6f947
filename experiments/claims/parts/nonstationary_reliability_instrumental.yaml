# Part 1 of 3 of nonstationary_reliability.yaml (issue 8's `nonstationary` regime, attempt 4):
# its (i), seeds 0-19. The study is about 3.5 h of this machine's 2 cores, longer than the
# share of one session its run folders are sure to survive, so it runs in parts of one
# session each (the same runs as the whole study's; criteria.py reads the three runs.csv).
#   python train.py --config experiments/claims/parts/nonstationary_reliability_instrumental.yaml
extends: ../nonstationary_reliability.yaml
study:
  out_dir: experiments/claims/parts/nonstationary_reliability_instrumental
  conditions: [paper_instrumental]
