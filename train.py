"""Train, resume or evaluate a pavrl agent (the same as ``pavrl train | resume | evaluate``).

    python train.py --config configs/paper_pavlovian.yaml [dotted.key=value ...]
    python train.py --config configs/study_paper.yaml      # a study: conditions x seeds
    python train.py --resume runs/paper_pavlovian [train.episodes=400 ...]
    python train.py --evaluate runs/paper_pavlovian/checkpoints/best.pt [--episodes 16]
                    [--render trajectories.png] [--pavlovian-weight 0] [env.map=...]

Exit codes (pavrl/cli.py): 0 done; 1 training stopped on a non-finite loss; 2 bad input or
a run folder another process holds, before any compute; 3 a write failed.
"""

import sys

from pavrl.cli import train_main as main

if __name__ == "__main__":
    sys.exit(main())
