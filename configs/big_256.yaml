# A generated 256 x 256 map (rooms joined by doors, a gated target room, GPS-denied patches):
# far beyond what tabular learning handles well. Instrumental deep agent; episodes of at
# most 4096 steps (16 x the side). Stepping costs the same as on the paper map
# (BENCHMARKS.md); the observation and the networks do not depend on the map size.
env:
  map: generated:256x256:0
  num_envs: 16
  task:
    max_steps: 4096
agent:
  pavlovian:
    weight: 0.0
train:
  name: big_256
  episodes: 300
