# experiments/count_bonus/count_bonus_long.yaml's deep agent on 64 x 64 finds the target, then loses
# it again (training successes 41 of 50 at episodes 351-400, 6-18 at the end) while its
# novelty reward stays above the mission's (about 60 per episode against 40 for a
# success): the cells it has not visited keep their full bonus. Here the bonus fades as
# the temperature does (agent.exploration.count_bonus_decay = 0.99 per episode: 0.05 of
# beta at episode 300), everything else the same:
#   python train.py --config experiments/count_bonus/count_bonus_decay.yaml   # writes experiments/count_bonus/count_bonus_decay/
study:
  out_dir: experiments/count_bonus/count_bonus_decay
  seeds: [0, 1]
  episodes: 600
  eval_every: 25
  eval_episodes: 4
  shard_runs: 2
  conditions:
    - name: deep_fourier_bonus_05_decay_64
      config: ../../configs/paper_instrumental.yaml
      overrides: [env.map=generated:64x64:0, env.task.max_steps=1024, env.task.step_penalty=0.1,
                  agent.network.position_octaves=7, agent.exploration.count_bonus=0.5,
                  agent.exploration.count_bonus_decay=0.99]
