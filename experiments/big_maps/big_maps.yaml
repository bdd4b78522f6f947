# Deep against tabular on a big generated map (128 x 128), the same budget (300 episodes,
# episodes of at most 16 x the side), one seed each (the CPU budget of one session):
#   python train.py --config experiments/big_maps/big_maps.yaml
# The deep agent: configs/big_128.yaml / big_256.yaml (instrumental Dueling Double DQN,
# observations and networks independent of the map size). The tabular agent: the paper's
# (configs/paper_tabular.yaml) on the same maps; its tables take 376 MiB even at 1024 x 1024,
# the largest map pavrl makes, under agent.tabular.max_table_bytes (1 GiB), so the refusal
# of tables too big (with their size, before any compute) needs a smaller limit there.
study:
  out_dir: experiments/big_maps/big_maps
  seeds: [0]
  episodes: 300
  eval_every: 25
  eval_episodes: 4
  conditions:
    - name: deep_128
      config: ../../configs/big_128.yaml
    - name: tabular_128
      config: ../../configs/paper_tabular.yaml
      overrides: [env.map=generated:128x128:0, env.task.max_steps=2048]
# The 256 x 256 pair with the size study's reward and schedules: experiments/map_sizes/map_sizes_256.yaml.
