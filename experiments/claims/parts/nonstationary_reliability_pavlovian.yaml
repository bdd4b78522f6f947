# Part 6 of 7 of nonstationary_reliability.yaml (issue 8's `nonstationary` regime, attempt 4):
# its (ii) paper_pavlovian, seeds 0-19, added after (i) had run (the regime's four
# conditions; its criterion compares (iv) with (i)). A study runs in parts that each fit
# one session of this machine; each part's runs.csv is committed as it finishes, and
# criteria.py reads the parts with the study's own. The same runs as the whole study's.
#   python train.py --config experiments/claims/parts/nonstationary_reliability_pavlovian.yaml
extends: ../nonstationary_reliability.yaml
study:
  out_dir: experiments/claims/parts/nonstationary_reliability_pavlovian
  conditions: [paper_pavlovian]
  # One lockstep shard (6 slots): the (ii) and (iii) parts run side by side, one per core.
  # Shards do not change a run's result.
  workers: 1
