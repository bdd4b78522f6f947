# experiments/map_sizes/map_sizes_visits_floor_128_long.yaml (128 x 128, the episodic visit memory and
# 0.1 per new cell, the temperature decaying 0.985 per episode to a floor of 0.02, 600 episodes,
# 2 seeds) with 4 times the replay, 200,000 team transitions instead of 50,000. There the softmax
# policy's successes peaked around episodes 200-250 and fell to 6% and 2% of the last 50, and
# the argmax was competent at one evaluation per seed, then lost it. A round of 16 failed
# episodes of 2048 steps writes 32,768 team transitions, so the default replay holds 1.5 rounds;
# with the count bonus on this map 4x the replay kept the successes in one seed of three.
# Does it keep them with the memory? One run per shard, two side by side (seeds 0 and 1 first,
# then 2 and 3: the runner skips finished runs):
#   python train.py --config experiments/map_sizes/map_sizes_visits_floor_128_buffer.yaml   # writes experiments/map_sizes/map_sizes_visits_floor_128_buffer/
study:
  out_dir: experiments/map_sizes/map_sizes_visits_floor_128_buffer
  seeds: [0, 1, 2, 3]
  episodes: 600
  eval_every: 25
  eval_episodes: 4
  launcher: processes
  workers: 2
  shard_runs: 1
  conditions:
    - name: deep_fourier_visits_floor_128_buffer_200k
      config: ../../configs/paper_instrumental.yaml
      overrides: [env.map=generated:128x128:0, env.task.max_steps=2048, env.task.step_penalty=0.1,
                  agent.network.position_octaves=7, env.task.observe_visits=true,
                  env.task.new_cell_reward=0.1, agent.exploration.decay=0.985,
                  agent.exploration.floor=0.02, train.buffer_size=200000]
