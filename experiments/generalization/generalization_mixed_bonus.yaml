# experiments/generalization/generalization_mixed.yaml's agent (400 generated maps of 16 x 16 to 37 x 25, the
# paper's 2400 episodes, temperature decay 0.997) plus the count bonus that made the deep
# agent find the target on 64 x 64 (experiments/count_bonus/README.md): each agent's replayed
# reward gains 0.5 * 0.997^e / sqrt(N), N the team's visits of the cell on that map (counts
# are per training map), e the run's finished episodes, so the bonus fades with the
# temperature. Everything else the same; 3 seeds in one lockstep shard. Then:
#   python -m pavrl.study.generalization experiments/generalization/generalization_mixed_bonus/runs/* \
#       --group seen=generated:37x25:0-9 --group held_out_16=generated:16x16:1000-1019 \
#       --group held_out_37x25=generated:37x25:1000-1009 --group paper=paper \
#       --episodes 4 --out experiments/generalization/generalization_mixed_bonus
study:
  out_dir: experiments/generalization/generalization_mixed_bonus
  seeds: [0, 1, 2]
  eval_every: 25
  eval_episodes: 4
  workers: 1
  conditions:
    - name: instrumental_bonus
      config: ../../configs/generalize_mixed.yaml
      overrides: [agent.exploration.count_bonus=0.5, agent.exploration.count_bonus_decay=0.997]
