# experiments/count_bonus/count_bonus_floor_900.yaml's two 64 x 64 runs again, the training unchanged,
# with train.eval_network=better: every checkpoint evaluates the argmax of both the online
# network and its Polyak average (the target network) and serves the one that scores higher
# (..._900_target.yaml evaluated the target network's alone: competent at every evaluation
# from episodes 651 and 475, where the online network's failed at both final checkpoints).
#   python train.py --config experiments/count_bonus/count_bonus_floor_900_better.yaml   # writes experiments/count_bonus/count_bonus_floor_900_better/
study:
  out_dir: experiments/count_bonus/count_bonus_floor_900_better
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
                  train.eval_network=better]
