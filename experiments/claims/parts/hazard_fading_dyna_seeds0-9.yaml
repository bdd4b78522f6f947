# Part 1 of 4 of hazard_fading.yaml's (iii) and (iv) (issue 8's claims):
# its (iii) paper_dyna, seeds 0-9. A study runs in parts that each fit one session of this
# machine, whose run folders may not survive to the next; each part's runs.csv is
# committed as it finishes, and criteria.py reads the parts with the study's own. The
# same runs as the whole study's (measured times: ../README.md).
#   python train.py --config experiments/claims/parts/hazard_fading_dyna_seeds0-9.yaml
extends: ../hazard_fading.yaml
study:
  out_dir: experiments/claims/parts/hazard_fading_dyna_seeds0-9
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
  lockstep_slots: 6
  conditions: [paper_dyna]
