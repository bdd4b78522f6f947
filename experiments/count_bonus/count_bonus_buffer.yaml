# Is the late fall of experiments/count_bonus/count_bonus_long.yaml's deep agent on 64 x 64 (training
# successes 41 of 50 at episodes 351-400, 6-18 of 50 at the end) a matter of replay
# capacity? Its 50,000 team transitions hold about 3 rounds of 16 episodes of 1024 steps;
# here 4 times as many (about 950 MiB), everything else the same:
#   python train.py --config experiments/count_bonus/count_bonus_buffer.yaml   # writes experiments/count_bonus/count_bonus_buffer/
study:
  out_dir: experiments/count_bonus/count_bonus_buffer
  seeds: [0, 1]
  episodes: 600
  eval_every: 25
  eval_episodes: 4
  shard_runs: 2
  conditions:
    - name: deep_fourier_bonus_05_64_buffer_200k
      config: ../../configs/paper_instrumental.yaml
      overrides: [env.map=generated:64x64:0, env.task.max_steps=1024, env.task.step_penalty=0.1,
                  agent.network.position_octaves=7, agent.exploration.count_bonus=0.5,
                  train.buffer_size=200000]
