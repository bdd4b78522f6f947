# Two one-seed probes of why the 128 x 128 recipe (experiments/count_bonus/count_bonus_floor_128.yaml)
# finds the target and then loses it, each one change to it, seed 0 (its 42 successes in
# 900 episodes are the baseline):
# - gamma 0.997 instead of 0.99. The shortest team mission is 162 steps and the softmax's
#   successful missions took over 1,000; with gamma = 0.99 (a horizon of about 100 steps)
#   the success bonus seen from 300 steps away is worth 0.99^300 = 5% of itself and the Q
#   values of neighbouring cells that far out differ by about 0.01 per step, below what
#   the network resolves; at 0.997 (horizon 333), about 5 times as much.
# - 4 times the replay (200,000 team transitions). A round of 16 failed episodes of 2048
#   steps writes 32,768 transitions, so the default 50,000 hold the last 1.5 rounds (on
#   64 x 64, where the recipe keeps its successes, 3 rounds): a success is gone from replay
#   two rounds later.
#   python train.py --config experiments/count_bonus/count_bonus_floor_128_probes.yaml   # writes experiments/count_bonus/count_bonus_floor_128_probes/
study:
  out_dir: experiments/count_bonus/count_bonus_floor_128_probes
  seeds: [0]
  episodes: 900
  eval_every: 25
  eval_episodes: 4
  shard_runs: 1
  launcher: processes
  workers: 2
  conditions:
    - name: deep_fourier_bonus_05_decay_128_floor002_gamma0997
      config: ../../configs/count_bonus_128.yaml
      overrides: [agent.dqn.gamma=0.997]
    - name: deep_fourier_bonus_05_decay_128_floor002_buffer_200k
      config: ../../configs/count_bonus_128.yaml
      overrides: [train.buffer_size=200000]
