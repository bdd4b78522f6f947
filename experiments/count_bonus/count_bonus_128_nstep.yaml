# The 4x-replay run of experiments/count_bonus/count_bonus_128_target_eval.yaml (seed 0) with n-step
# returns of 10 and 30 steps instead of 3, evaluated by the target network's argmax. At its
# best checkpoint the 3-step run's values hardly told the actions apart (median gap between
# an agent's best and second-best action value 0.003, where a value that had converged
# would give about 0.2 * 0.99^d, 0.04 at the 162 steps of the oracle): the success has to
# be backed up over 160 steps, one n-step window per target-network lag. Longer windows
# carry it there in fewer backups (at the price of the behaviour policy's bias).
#   python train.py --config experiments/count_bonus/count_bonus_128_nstep.yaml   # writes experiments/count_bonus/count_bonus_128_nstep/
study:
  out_dir: experiments/count_bonus/count_bonus_128_nstep
  seeds: [0]
  episodes: 900
  eval_every: 25
  eval_episodes: 16
  shard_runs: 1
  launcher: processes
  workers: 2
  conditions:
    - name: deep_fourier_bonus_05_decay_128_floor002_buffer_200k_nstep10_target_argmax
      config: ../../configs/count_bonus_128.yaml
      overrides:
        - train.buffer_size=200000
        - agent.dqn.n_step=10
        - train.eval_network=target
        - train.eval_temperature=0
        - train.keep_checkpoints=40
    - name: deep_fourier_bonus_05_decay_128_floor002_buffer_200k_nstep30_target_argmax
      config: ../../configs/count_bonus_128.yaml
      overrides:
        - train.buffer_size=200000
        - agent.dqn.n_step=30
        - train.eval_network=target
        - train.eval_temperature=0
        - train.keep_checkpoints=40
