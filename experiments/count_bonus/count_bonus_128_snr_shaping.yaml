# The 4x-replay recipe of experiments/count_bonus/count_bonus_128_target_eval.yaml with the SNR
# progress term weighted 10 instead of 1 (env.task.snr_progress_weight), evaluated by the
# target network's argmax. Beyond 100 cells from the target the 3-step run's values carry
# no direction (its argmax shortens the path as often as a uniform action, experiments/count_bonus/README.md),
# and the reward has none there either: out of line of sight a step towards the beacon at
# 150 m gains 35 log10(150 / 149) = 0.1 dB of SNR, 0.01 reward units at weight 1, beside a
# step cost of 0.1 and bootstrapped targets of about -10. At weight 10 the step is worth
# 0.1 at once, with no backing-up needed. The term is a difference of a potential (the SNR),
# so it sums to (final - initial) SNR over an episode and pays nothing for lingering.
# tabular_128_snr10 is the paper's tabular agent on the same map with the same reward and
# budget, its temperature and learning rate on the deep agent's schedule (decay 0.995 per
# episode, temperature floor 0.02); it has no count bonus (it explores by its untried
# actions' initial value 0, above what a step costs) and no target network (evaluated at
# its argmax).
#   python train.py --config experiments/count_bonus/count_bonus_128_snr_shaping.yaml   # writes experiments/count_bonus/count_bonus_128_snr_shaping/
study:
  out_dir: experiments/count_bonus/count_bonus_128_snr_shaping
  seeds: [0, 1, 2]
  episodes: 900
  eval_every: 25
  eval_episodes: 16
  shard_runs: 1
  launcher: processes
  workers: 2
  conditions:
    - name: deep_fourier_bonus_05_decay_128_floor002_buffer_200k_snr10_target_argmax
      config: ../../configs/count_bonus_128.yaml
      overrides:
        - train.buffer_size=200000
        - env.task.snr_progress_weight=10
        - train.eval_network=target
        - train.eval_temperature=0
        - train.keep_checkpoints=40
    - name: tabular_128_snr10
      config: ../../configs/paper_tabular.yaml
      overrides: [env.map=generated:128x128:0, env.task.max_steps=2048, env.task.step_penalty=0.1,
                  env.task.snr_progress_weight=10, agent.exploration.decay=0.995,
                  agent.exploration.floor=0.02, agent.tabular.lr_decay=0.995]
