#!/usr/bin/env bash
# The frozen checkpoints of the 128 x 128 4x-replay runs, each evaluated on 64 episodes by
# its online and its target network, at the argmax (temperature 0) and at softmax
# temperatures 0.01 and 0.02; one JSON per evaluation beside this script, then table.md.
#   bash experiments/count_bonus/count_bonus_128_frozen_policies/evaluate.sh
set -euo pipefail
here=$(dirname "$0")
for run in experiments/count_bonus/count_bonus_floor_128_probes/runs/*buffer_200k_seed0 experiments/count_bonus/count_bonus_floor_128_buffer/runs/*seed[12]; do
  seed=${run##*seed}
  for checkpoint in "$run"/checkpoints/ckpt_*.pt; do
    name=$(basename "$checkpoint" .pt)
    for network in online target; do
      for tau in 0 0.01 0.02; do
        python train.py --evaluate "$checkpoint" --episodes 64 --network $network --temperature $tau \
          --out "$here/seed${seed}_${name}_${network}_${tau}.json" > /dev/null
      done
    done
  done
done
python - "$here" <<'PY'
import json, sys
from pathlib import Path
here = Path(sys.argv[1])
rows = {}
for path in sorted(here.glob("seed*.json")):
    seed, _, episode, network, tau = path.stem.split("_")
    report = json.loads(path.read_text())
    steps = report["mean_steps_to_mission"]
    rows.setdefault((seed, int(episode)), {})[network, tau] = (
        f"{report['success_rate']:.2f}" + (f" ({steps:.0f})" if steps else "")
    )
columns = [(n, t) for n in ("online", "target") for t in ("0", "0.01", "0.02")]
lines = ["| run | episode | " + " | ".join(f"{n} tau {t}" for n, t in columns) + " |"]
lines.append("|---" * (2 + len(columns)) + "|")
for (seed, episode), cells in sorted(rows.items()):
    lines.append(f"| {seed} | {episode} | " + " | ".join(cells.get(c, "") for c in columns) + " |")
(here / "table.md").write_text("\n".join(lines) + "\n")
print("\n".join(lines))
PY
