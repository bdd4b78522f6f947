# The 4x-replay runs of experiments/count_bonus/count_bonus_floor_128_probes.yaml (seed 0) and
# experiments/count_bonus/count_bonus_floor_128_buffer.yaml (seeds 1, 2) again, the training unchanged,
# evaluated at every checkpoint by the policy that their frozen checkpoints showed to work:
# the target network (the online one's Polyak average) at softmax temperature 0.01, on 16
# episodes. Their frozen online networks' argmax never succeeded, and their softmax at
# 0.01 went from 59% of 64 episodes (episode 850) to 0% (episode 901) within one round;
# the target network of the same checkpoints: 44%, 86% and 67% (experiments/count_bonus/README.md).
#   python train.py --config experiments/count_bonus/count_bonus_128_target_eval.yaml   # writes experiments/count_bonus/count_bonus_128_target_eval/
study:
  out_dir: experiments/count_bonus/count_bonus_128_target_eval
  seeds: [0, 1, 2]
  episodes: 900
  eval_every: 25
  eval_episodes: 16
  shard_runs: 1
  launcher: processes
  workers: 2
  conditions:
    - name: deep_fourier_bonus_05_decay_128_floor002_buffer_200k_target_tau001
      config: ../../configs/count_bonus_128.yaml
      overrides:
        - train.buffer_size=200000
        - train.eval_network=target
        - train.eval_temperature=0.01
        - train.keep_checkpoints=40
