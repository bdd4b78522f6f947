# The 128 x 128 recipe that made the deep agent's argmax competent there
# (experiments/count_bonus/count_bonus_128_snr_shaping.yaml: count bonus 0.5 fading at 0.995 per
# episode, temperature to a floor of 0.02, 4x replay, the SNR progress term weighted 10,
# evaluated by the target network's argmax) on the generated 256 x 256 map, episodes of at
# most 4096 steps (16 x the side). With the paper's reward neither agent came within radio
# range of the target there in 300 episodes (experiments/map_sizes/map_sizes_256.yaml).
#   python train.py --config experiments/count_bonus/count_bonus_256_snr_shaping.yaml   # writes experiments/count_bonus/count_bonus_256_snr_shaping/
# Seed 0 only: seed 1 was started beside it and stopped at episode 432 (no episode within
# radio range by then) to give its core to another study; `seeds: [0, 1]` with
# `launcher: processes` and `workers: 2` runs both.
study:
  out_dir: experiments/count_bonus/count_bonus_256_snr_shaping
  seeds: [0]
  episodes: 900
  eval_every: 25
  eval_episodes: 16
  shard_runs: 1
  workers: 1
  conditions:
    - name: deep_fourier_bonus_05_decay_256_floor002_buffer_200k_snr10_target_argmax
      config: ../../configs/count_bonus_128.yaml
      overrides:
        - env.map=generated:256x256:0
        - env.task.max_steps=4096
        - train.buffer_size=200000
        - env.task.snr_progress_weight=10
        - train.eval_network=target
        - train.eval_temperature=0
        - train.keep_checkpoints=40
