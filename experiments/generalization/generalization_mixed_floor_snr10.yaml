# experiments/generalization/generalization_mixed_floor.yaml (400 generated maps of 16 x 16 to 37 x 25, the
# temperature's floor at 0.02, 2400 episodes, the three seeds in one lockstep shard) with one
# change: the SNR progress term weighted 10 instead of 1 (env.task.snr_progress_weight), which
# made the deep agent's argmax competent on 128 x 128 (experiments/count_bonus/count_bonus_128_snr_shaping.yaml)
# by giving the cells far from the target the direction their values lacked. Does it teach
# the 37 x 25 maps' skill that no variant learned? Then:
#   python -m pavrl.study.generalization experiments/generalization/generalization_mixed_floor_snr10/runs/* \
#       --group seen=generated:37x25:0-9 --group held_out_16=generated:16x16:1000-1019 \
#       --group held_out_37x25=generated:37x25:1000-1009 --group paper=paper \
#       --episodes 4 --out experiments/generalization/generalization_mixed_floor_snr10
study:
  out_dir: experiments/generalization/generalization_mixed_floor_snr10
  seeds: [0, 1, 2]
  eval_every: 25
  eval_episodes: 4
  workers: 1
  conditions:
    - name: instrumental_floor_snr10
      config: ../../configs/generalize_mixed.yaml
      overrides: [agent.exploration.floor=0.02, env.task.snr_progress_weight=10]
