# Issue 7 item 5 (experiments/encoder/README.md): does the MLP encoder (the flattened patch
# straight into the encoder's MLP, batched matmuls under lockstep) learn the paper task as
# well as the convolutional one? Condition (i) on the paper map and reward, 10 seeds each,
# in lockstep shards.
#   python train.py --config experiments/encoder/mlp_vs_conv.yaml   # writes experiments/encoder/mlp_vs_conv/
study:
  out_dir: experiments/encoder/mlp_vs_conv
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
  eval_every: 20
  eval_episodes: 4
  launcher: processes
  workers: 2
  conditions:
    - name: conv
      config: ../../configs/paper_instrumental.yaml
      overrides: [agent.network.encoder=conv]
    - name: mlp
      config: ../../configs/paper_instrumental.yaml
      overrides: [agent.network.encoder=mlp]
