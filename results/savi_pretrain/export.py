"""Write the SAVi of a pre-training checkpoint without optimiser or RNG state (a few MB, for ``--savi``).

python results/savi_pretrain/export.py RUN/checkpoints/best.pt OUT/savi.pt
"""

from __future__ import annotations

import sys
from pathlib import Path

from sold_agent.train.checkpoint import load_checkpoint, save_checkpoint


def main() -> None:
    if len(sys.argv) != 3:
        raise SystemExit(__doc__)
    state = load_checkpoint(Path(sys.argv[1]))
    if state.get("kind") != "pretrain":
        raise SystemExit(f"{sys.argv[1]} is a {state.get('kind')!r} checkpoint, not a SAVi pre-training one")
    kept = {k: state[k] for k in ("kind", "preset", "config", "step", "model")}
    note = "model only (no optimiser or RNG state): for --savi, not for --resume"
    save_checkpoint(Path(sys.argv[2]), {**kept, "extra": {**state.get("extra", {}), "note": note}})
    print(sys.argv[2])


if __name__ == "__main__":
    main()
