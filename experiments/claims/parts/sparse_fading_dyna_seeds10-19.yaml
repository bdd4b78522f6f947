# Part 2 of 4 of sparse_fading.yaml's (iii) and (iv) (issue 8's claims, experiments/claims/README.md):
# its (iii) paper_dyna, seeds 10-19 (about 1.2 h of this machine's 2 cores, estimated from the
# regime's measured runs), so that each part fits one session, the share of this machine's
# time its run folders are sure to survive. The same runs as the whole study's; criteria.py
# reads the parts' runs.csv with the study's own.
#   python train.py --config experiments/claims/parts/sparse_fading_dyna_seeds10-19.yaml
extends: ../sparse_fading.yaml
study:
  out_dir: experiments/claims/parts/sparse_fading_dyna_seeds10-19
  seeds: [10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
  lockstep_slots: 6
  conditions: [paper_dyna]
