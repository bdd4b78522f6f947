# A generated 512 x 512 map (rooms joined by doors, a gated target room, GPS-denied patches):
# far beyond what tabular learning handles well. Instrumental deep agent; episodes of at
# most 8192 steps (16 x the side). Stepping costs the same as on the paper map
# (BENCHMARKS.md); the observation and the networks do not depend on the map size.
env:
  map: generated:512x512:0
  num_envs: 16
  task:
    max_steps: 8192
agent:
  pavlovian:
    weight: 0.0
train:
  name: big_512
  episodes: 300
