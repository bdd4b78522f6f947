study:
  out_dir: experiments/map_sizes/map_sizes
  seeds:
  - 0
  - 1
  conditions:
  - name: deep_16
    config: paper_instrumental.yaml
    overrides:
    - env.map=generated:16x16:0
    - env.task.max_steps=256
    - env.task.step_penalty=0.1
  - name: tabular_16
    config: paper_tabular.yaml
    overrides:
    - env.map=generated:16x16:0
    - env.task.max_steps=256
    - env.task.step_penalty=0.1
    - agent.exploration.decay=0.99
    - agent.tabular.lr_decay=0.99
  - name: deep_32
    config: paper_instrumental.yaml
    overrides:
    - env.map=generated:32x32:0
    - env.task.max_steps=512
    - env.task.step_penalty=0.1
  - name: tabular_32
    config: paper_tabular.yaml
    overrides:
    - env.map=generated:32x32:0
    - env.task.max_steps=512
    - env.task.step_penalty=0.1
    - agent.exploration.decay=0.99
    - agent.tabular.lr_decay=0.99
  - name: deep_64
    config: paper_instrumental.yaml
    overrides:
    - env.map=generated:64x64:0
    - env.task.max_steps=1024
    - env.task.step_penalty=0.1
  - name: tabular_64
    config: paper_tabular.yaml
    overrides:
    - env.map=generated:64x64:0
    - env.task.max_steps=1024
    - env.task.step_penalty=0.1
    - agent.exploration.decay=0.99
    - agent.tabular.lr_decay=0.99
  - name: deep_128
    config: paper_instrumental.yaml
    overrides:
    - env.map=generated:128x128:0
    - env.task.max_steps=2048
    - env.task.step_penalty=0.1
  - name: tabular_128
    config: paper_tabular.yaml
    overrides:
    - env.map=generated:128x128:0
    - env.task.max_steps=2048
    - env.task.step_penalty=0.1
    - agent.exploration.decay=0.99
    - agent.tabular.lr_decay=0.99
  - name: deep_fourier_16
    config: paper_instrumental.yaml
    overrides:
    - env.map=generated:16x16:0
    - env.task.max_steps=256
    - env.task.step_penalty=0.1
    - agent.network.position_octaves=7
  - name: deep_fourier_32
    config: paper_instrumental.yaml
    overrides:
    - env.map=generated:32x32:0
    - env.task.max_steps=512
    - env.task.step_penalty=0.1
    - agent.network.position_octaves=7
  - name: deep_fourier_64
    config: paper_instrumental.yaml
    overrides:
    - env.map=generated:64x64:0
    - env.task.max_steps=1024
    - env.task.step_penalty=0.1
    - agent.network.position_octaves=7
  - name: deep_fourier_128
    config: paper_instrumental.yaml
    overrides:
    - env.map=generated:128x128:0
    - env.task.max_steps=2048
    - env.task.step_penalty=0.1
    - agent.network.position_octaves=7
  - name: deep_fourier_pavlovian_16
    config: paper_pavlovian.yaml
    overrides:
    - env.map=generated:16x16:0
    - env.task.max_steps=256
    - env.task.step_penalty=0.1
    - agent.network.position_octaves=7
  - name: deep_fourier_pavlovian_32
    config: paper_pavlovian.yaml
    overrides:
    - env.map=generated:32x32:0
    - env.task.max_steps=512
    - env.task.step_penalty=0.1
    - agent.network.position_octaves=7
  - name: deep_fourier_pavlovian_64
    config: paper_pavlovian.yaml
    overrides:
    - env.map=generated:64x64:0
    - env.task.max_steps=1024
    - env.task.step_penalty=0.1
    - agent.network.position_octaves=7
  - name: deep_fourier_dyna_64
    config: paper_dyna.yaml
    overrides:
    - env.map=generated:64x64:0
    - env.task.max_steps=1024
    - env.task.step_penalty=0.1
    - agent.network.position_octaves=7
  episodes: 300
  eval_every: 25
  eval_episodes: 4
  competent_success: 0.9
  threads: 1
  launcher: serial
  workers: 2
  ray_address: ''
  ray_retries: 2
  lockstep: true
  lockstep_slots: 16
  shard_runs: 2
  smoothing_window: 10
  bootstrap_resamples: 2000
