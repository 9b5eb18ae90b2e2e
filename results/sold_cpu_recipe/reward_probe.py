"""How well can the reward be read from what the agent sees? An offline probe on a run's replay buffer.

    python results/sold_cpu_recipe/reward_probe.py runs/pixel-reach/checkpoints/latest.pt --features slots
    python results/sold_cpu_recipe/reward_probe.py runs/pixel-reach/checkpoints/latest.pt --features pixels

Needs the agent's venv (torch) and a training checkpoint with its replay buffer (``sold-agent train``'s
``checkpoints/latest.pt``; the slot cache R2 stores the slots the policy saw). Every fifth episode is held
out; a model is fitted to the reward of the other four fifths and scored on the held-out steps: Pearson
correlation, and the mean prediction where the true reward is high (> 0.5, gripper near the target).

- ``slots``: a relational probe on the cached slots, an MLP over every ordered pair of slots, averaged,
  then an MLP to the reward: it can compare any two slots, which a gripper-to-target distance needs.
- ``pixels``: a 4-layer CNN on the 64x64 frames: what a single frame holds, without SAVi.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch
from torch import nn

HOLD_OUT = 5  # every fifth episode is held out


class PairProbe(nn.Module):
    """Slots (B, K, D) -> reward (B,): mean over the K^2 ordered pairs of an MLP, then an MLP."""

    def __init__(self, dim: int, hidden: int = 128) -> None:
        super().__init__()
        self.pair = nn.Sequential(nn.Linear(2 * dim, hidden), nn.SiLU(), nn.Linear(hidden, hidden), nn.SiLU())
        self.head = nn.Sequential(nn.Linear(hidden, hidden), nn.SiLU(), nn.Linear(hidden, 1))

    def forward(self, slots: torch.Tensor) -> torch.Tensor:
        b, k, d = slots.shape
        pairs = torch.cat([slots[:, :, None].expand(b, k, k, d), slots[:, None].expand(b, k, k, d)], dim=-1)
        return self.head(self.pair(pairs).mean(dim=(1, 2))).squeeze(-1)


class FrameProbe(nn.Module):
    """Frames uint8 (B, 64, 64, 3) -> reward (B,)."""

    def __init__(self) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        for c_in, c_out in ((3, 32), (32, 64), (64, 64), (64, 64)):
            layers += [nn.Conv2d(c_in, c_out, 4, 2, 1), nn.SiLU()]
        self.net = nn.Sequential(*layers, nn.Flatten(), nn.Linear(64 * 4 * 4, 128), nn.SiLU(), nn.Linear(128, 1))

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        return self.net(frames.permute(0, 3, 1, 2).float() / 255.0 - 0.5).squeeze(-1)


def episode_ids(is_first: torch.Tensor) -> torch.Tensor:
    """The episode number of every replay step (B,), counted from the is_first flags."""
    return torch.cumsum(is_first.long(), dim=0) - 1


def score(pred: torch.Tensor, true: torch.Tensor) -> dict[str, float]:
    high = true > 0.5
    return {
        "corr": float(torch.corrcoef(torch.stack([pred, true]))[0, 1]),
        "mse": float(((pred - true) ** 2).mean()),
        "n_high": int(high.sum()),
        "pred_where_high": float(pred[high].mean()) if high.any() else float("nan"),
        "true_where_high": float(true[high].mean()) if high.any() else float("nan"),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("checkpoint", type=Path)
    parser.add_argument("--features", choices=("slots", "pixels"), required=True)
    parser.add_argument("--steps", type=int, default=3000, help="Adam steps")
    parser.add_argument("--batch", type=int, default=128)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    generator = torch.Generator().manual_seed(args.seed)
    torch.manual_seed(args.seed)
    arrays = torch.load(args.checkpoint, map_location="cpu", weights_only=False)["replay"]["arrays"]
    reward, is_first = arrays["reward"].float(), arrays["is_first"]
    episode = episode_ids(is_first)
    usable = ~is_first  # the reset step's reward is an unused zero (agent.md §1)
    train = (usable & (episode % HOLD_OUT != 0)).nonzero().squeeze(1)
    held = (usable & (episode % HOLD_OUT == 0)).nonzero().squeeze(1)
    if args.features == "slots":
        if "slots" not in arrays:
            raise SystemExit(f"{args.checkpoint}: the replay holds no slots (a run without the slot cache R2)")
        x = arrays["slots"].float()
        mean, std = x[train].mean(dim=(0, 1)), x[train].std(dim=(0, 1)) + 1e-6
        x = (x - mean) / std
        model: nn.Module = PairProbe(x.shape[-1])
    else:
        x = arrays["obs"]
        model = FrameProbe()
    optimiser = torch.optim.Adam(model.parameters(), lr=1e-3)
    start = time.time()
    for step in range(1, args.steps + 1):
        batch = train[torch.randint(len(train), (args.batch,), generator=generator)]
        loss = ((model(x[batch]) - reward[batch]) ** 2).mean()
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        if step % 500 == 0 or step == args.steps:
            with torch.no_grad():
                pred = torch.cat([model(x[held[i : i + 512]]) for i in range(0, len(held), 512)])
            line = {"step": step, "seconds": round(time.time() - start, 1), "train_loss": loss.item()}
            print(json.dumps({**line, **score(pred, reward[held])}), flush=True)
    print(json.dumps({"features": args.features, "train_steps": len(train), "held_out_steps": len(held)}))


if __name__ == "__main__":
    main()
