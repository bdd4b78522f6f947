# The 4x-replay run of experiments/count_bonus/count_bonus_128_target_eval.yaml (seed 0) with
# gamma = 0.997 instead of 0.99. Its best checkpoint's values hardly tell the actions
# apart: the median gap between an agent's best and second-best action value is 0.003
# reward units (a step costs 0.1), its softmax at 0.01 takes the argmax in 41% of the
# agent-steps, and at 0.001 (92% argmax) it never succeeds. With gamma = 0.99 the success
# seen from d steps away is worth 0.99^d of itself (5% at 300), so values far from the
# target cannot tell one direction from another; at 0.997, 41% at 300. The gamma probe of
# experiments/count_bonus/count_bonus_floor_128_probes.yaml had the default replay and never found
# the target; this one has the 4x replay that made the successes persist.
#   python train.py --config experiments/count_bonus/count_bonus_128_gamma_buffer.yaml   # writes experiments/count_bonus/count_bonus_128_gamma_buffer/
study:
  out_dir: experiments/count_bonus/count_bonus_128_gamma_buffer
  seeds: [0]
  episodes: 900
  eval_every: 25
  eval_episodes: 16
  shard_runs: 1
  launcher: processes
  workers: 1
  conditions:
    - name: deep_fourier_bonus_05_decay_128_floor002_buffer_200k_gamma0997_target_tau001
      config: ../../configs/count_bonus_128.yaml
      overrides:
        - train.buffer_size=200000
        - agent.dqn.gamma=0.997
        - train.eval_network=target
        - train.eval_temperature=0.01
        - train.keep_checkpoints=40
