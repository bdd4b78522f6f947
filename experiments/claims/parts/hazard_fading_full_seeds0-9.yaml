# Part 3 of 4 of hazard_fading.yaml's (iii) and (iv) (issue 8's claims, experiments/claims/README.md):
# its (iv) paper_full, seeds 0-9 (about 40 min of this machine's 2 cores, estimated from the
# regime's measured runs), so that each part fits one session, the share of this machine's
# time its run folders are sure to survive. The same runs as the whole study's; criteria.py
# reads the parts' runs.csv with the study's own.
#   python train.py --config experiments/claims/parts/hazard_fading_full_seeds0-9.yaml
extends: ../hazard_fading.yaml
study:
  out_dir: experiments/claims/parts/hazard_fading_full_seeds0-9
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
  lockstep_slots: 6
  conditions: [paper_full]
