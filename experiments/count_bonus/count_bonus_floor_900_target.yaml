# experiments/count_bonus/count_bonus_floor_900.yaml's two 64 x 64 runs again, the training unchanged,
# evaluated at every checkpoint by the argmax of the target network (the online network's
# Polyak average) instead of the online network's. There the online argmax was competent
# at 5 and 4 of each seed's 12 evaluations after episode 600 and failed at both final
# checkpoints: is the slower-moving network the steadier greedy policy where the values
# can rank the directions (the oracle's mission is 67 steps)?
#   python train.py --config experiments/count_bonus/count_bonus_floor_900_target.yaml   # writes experiments/count_bonus/count_bonus_floor_900_target/
study:
  out_dir: experiments/count_bonus/count_bonus_floor_900_target
  seeds: [0, 1]
  episodes: 900
  eval_every: 25
  eval_episodes: 4
  shard_runs: 2
  conditions:
    - name: deep_fourier_bonus_05_decay_64_floor002
      config: ../../configs/paper_instrumental.yaml
      overrides: [env.map=generated:64x64:0, env.task.max_steps=1024, env.task.step_penalty=0.1,
                  agent.network.position_octaves=7, agent.exploration.count_bonus=0.5,
                  agent.exploration.count_bonus_decay=0.99, agent.exploration.floor=0.02,
                  train.eval_network=target]
