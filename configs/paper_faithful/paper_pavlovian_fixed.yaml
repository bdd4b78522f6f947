# Paper-faithful (ii) with the paper's cue values, innate, instead of learned ones (entering
# a gate +5, entering a GPS-denied area -5, each step out of line of sight -2) and its
# constant Pavlovian bias (w_P = 1 throughout). configs/paper_pavlovian.yaml is the design
# that ends competent.
env:
  map: paper
  num_envs: 16
agent:
  pavlovian:
    weight: 1.0
    cues:
      mode: innate
train:
  name: paper_faithful_pavlovian_fixed
  episodes: 300
