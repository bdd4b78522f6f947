# Part 4 of 4 of hazard_fading.yaml's (iii) and (iv) (issue 8's claims):
# its (iv) paper_full, seeds 10-19. A study runs in parts that each fit one session of this
# machine, whose run folders may not survive to the next; each part's runs.csv is
# committed as it finishes, and criteria.py reads the parts with the study's own. The
# same runs as the whole study's (measured times: ../README.md).
#   python train.py --config experiments/claims/parts/hazard_fading_full_seeds10-19.yaml
extends: ../hazard_fading.yaml
study:
  out_dir: experiments/claims/parts/hazard_fading_full_seeds10-19
  seeds: [10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
  lockstep_slots: 6
  conditions: [paper_full]
