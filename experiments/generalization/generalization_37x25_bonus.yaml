# experiments/generalization/generalization_37x25.yaml's agent (200 generated 37 x 25 maps, 1500 episodes,
# temperature decay 0.995) plus the fading count bonus (experiments/count_bonus/README.md):
# each agent's replayed reward gains 0.5 * 0.995^e / sqrt(N), N the team's visits of the
# cell on that map, e the run's finished episodes. Everything else the same; 3 seeds in
# one lockstep shard. Then:
#   python -m pavrl.study.generalization experiments/generalization/generalization_37x25_bonus/runs/* \
#       --group seen=generated:37x25:0-9 --group held_out=generated:37x25:1000-1019 \
#       --group paper=paper --episodes 4 --out experiments/generalization/generalization_37x25_bonus
study:
  out_dir: experiments/generalization/generalization_37x25_bonus
  seeds: [0, 1, 2]
  eval_every: 25
  eval_episodes: 4
  workers: 1
  conditions:
    - name: instrumental_bonus
      config: ../../configs/generalize_37x25.yaml
      overrides: [agent.exploration.count_bonus=0.5, agent.exploration.count_bonus_decay=0.995]
