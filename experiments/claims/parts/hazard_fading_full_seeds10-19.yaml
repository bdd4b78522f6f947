# Part 4 of 4 of hazard_fading.yaml's (iii) and (iv) (issue 8's claims, experiments/claims/README.md):
# its (iv) paper_full, seeds 10-19 (about 40 min of this machine's 2 cores, estimated from the
# regime's measured runs), so that each part fits one session, the share of this machine's
# time its run folders are sure to survive. The same runs as the whole study's; criteria.py
# reads the parts' runs.csv with the study's own.
#   python train.py --config experiments/claims/parts/hazard_fading_full_seeds10-19.yaml
extends: ../hazard_fading.yaml
study:
  out_dir: experiments/claims/parts/hazard_fading_full_seeds10-19
  seeds: [10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
  lockstep_slots: 6
  conditions: [paper_full]
