"""How many scenes does a reward model need to find the odd one out? An offline study on state slots.

    python results/sold_state_r12/reward_scenes.py --env SOLD/ReachDistinct-v0 --out reward_scenes_distinct

Needs the agent's venv (torch) with matplotlib. It plays episodes of the task with R12's three kinds in turn
(random, the scripted oracle, per-step mixed; ``sold_agent.data.collect``) on seeds 8,000,000 on (disjoint
from training, the evaluation seeds 123-222, the probe's 5,000,000 and ``state_diagnosis.py``'s 7,000,000),
turns every frame into sold-state's slots, and fits a small transformer from one frame's slots to the reward
of reaching that frame, on the first 150, 300, ... training episodes. Every fit is scored on the same
held-out episodes (played after the training pool, so never fitted): Pearson correlation, and the mean
prediction where the true reward is above 1 (the gripper within about 3 cm of the target).

``--augment colours``: each training sample's object colours go through one random map of colour space,
the same for every object of the frame (a permutation of the RGB channels, each channel inverted or not).
The map is one-to-one, so it keeps which colours are equal, and with them the odd one out and the reward of
the Distinct tasks (not of Specific, whose target is red). It asks whether the fits fail for lack of scenes or
for lack of colour pairs: 16 colours give 240 ordered target-distractor pairs.

Prints one JSON line per fit and writes OUT.json and OUT.png.
"""

from __future__ import annotations

import argparse
import itertools
import json
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn

from sold_agent import envs
from sold_agent.data.collect import episode_kind, scripted_action
from sold_agent.world_model.state_slots import POSITION_SCALE, StateSlots

SEED_BASE = 8_000_000
COLOUR = slice(10, 13)  # the RGB features of a state slot (sold_agent.world_model.state_slots)
TYPE_OBJECT = 1
HIGH = 1.0  # a reward above this: the gripper within about 3 cm of the target (dense reward, two sim steps)


def play(env, maker: StateSlots, index: int) -> tuple[np.ndarray, np.ndarray]:
    """Episode ``index`` -> slots (T, N, 14) of the frames after each step and their rewards (T,)."""
    seed = SEED_BASE + index
    kind = episode_kind("thirds", index)
    _, info = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    oracle = envs.scripted_policy(env)
    oracle.reset()
    space = env.action_space
    _, previous = maker(envs.scene_entities(info), None)
    slots, rewards = [], []
    done = False
    while not done:
        action = scripted_action(kind, oracle, info, rng, space.low, space.high)
        if action is None:
            action = rng.uniform(space.low, space.high).astype(np.float32)
        _, reward, terminated, truncated, info = env.step(action)
        done = terminated or truncated
        frame, previous = maker(envs.scene_entities(info), previous)
        slots.append(frame)
        rewards.append(float(reward))
    return np.stack(slots), np.asarray(rewards, np.float32)


class RewardModel(nn.Module):
    """One frame's slots (B, N, 14) -> reward (B,): a [out] token and the slots through a 2-layer
    transformer of width 64 (the size of the small preset's SATs), then an MLP on the token."""

    def __init__(self, features: int, dim: int = 64) -> None:
        super().__init__()
        self.embed = nn.Linear(features, dim)
        self.token = nn.Parameter(torch.zeros(1, 1, dim))
        layer = nn.TransformerEncoderLayer(dim, 4, 128, dropout=0.0, batch_first=True, norm_first=True)
        self.body = nn.TransformerEncoder(layer, 2, enable_nested_tensor=False)
        self.head = nn.Sequential(nn.LayerNorm(dim), nn.Linear(dim, 128), nn.SiLU(), nn.Linear(128, 1))

    def forward(self, slots: torch.Tensor) -> torch.Tensor:
        x = torch.cat([self.token.expand(len(slots), -1, -1), self.embed(slots)], dim=1)
        return self.head(self.body(x)[:, 0]).squeeze(-1)


def colour_map(slots: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    """slots (B, N, 14) -> the same with every object's RGB through one random one-to-one map per sample."""
    out = slots.clone()
    b = len(slots)
    order = torch.argsort(torch.rand(b, 3, generator=generator), dim=1)  # a channel permutation per sample
    flip = torch.rand(b, 1, 3, generator=generator) < 0.5
    rgb = torch.gather(slots[..., COLOUR], 2, order[:, None, :].expand(-1, slots.shape[1], -1))
    rgb = torch.where(flip, 1.0 - rgb, rgb)
    is_object = slots[..., TYPE_OBJECT : TYPE_OBJECT + 1] > 0.5
    out[..., COLOUR] = torch.where(is_object, rgb, slots[..., COLOUR])
    return out


POSITION, VELOCITY = slice(4, 7), slice(7, 10)  # a state slot's position and velocity features


def moved_gripper(slots: torch.Tensor, onto: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Counterfactual frames: slots (B, N, 14) with the gripper (slot 0) put at rest onto object slot
    ``onto`` (B,) -> (slots, the true reward there). Object 0 (slot 1) is the target; the reward of an agent
    step at rest is 2 exp(-20 d), d the gripper-target distance in metres (envs.md §5, two simulator steps)."""
    out = slots.clone()
    rows = torch.arange(len(slots))
    out[:, 0, POSITION] = slots[rows, onto][:, POSITION]
    out[:, 0, VELOCITY] = 0.0
    metres = POSITION_SCALE * (out[:, 0, POSITION] - slots[:, 1, POSITION]).norm(dim=-1)
    return out, 2.0 * torch.exp(-20.0 * metres)


def score(pred: torch.Tensor, true: torch.Tensor) -> dict[str, float]:
    high = true > HIGH
    return {
        "corr": float(torch.corrcoef(torch.stack([pred, true]))[0, 1]),
        "rmse": float(((pred - true) ** 2).mean().sqrt()),
        "frames_high": int(high.sum()),
        "true_where_high": float(true[high].mean()) if high.any() else float("nan"),
        "pred_where_high": float(pred[high].mean()) if high.any() else float("nan"),
    }


def fit(x, y, held_x, held_y, steps: int, seed: int, augment: bool) -> dict[str, float]:
    """Fit on (x, y) (a tenth of the frames, by episode order, picks the stopping step); score on held."""
    generator = torch.Generator().manual_seed(seed)
    torch.manual_seed(seed)
    cut = len(x) // 10
    stop_x, stop_y, x, y = x[:cut], y[:cut], x[cut:], y[cut:]
    model = RewardModel(x.shape[-1])
    optimiser = torch.optim.Adam(model.parameters(), lr=1e-3)
    best, best_state, best_step = float("inf"), None, 0
    for step in range(1, steps + 1):
        batch = torch.randint(len(x), (256,), generator=generator)
        inputs = colour_map(x[batch], generator) if augment else x[batch]
        loss = ((model(inputs) - y[batch]) ** 2).mean()
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        if step % 100 == 0:
            with torch.no_grad():
                stop = float(((model(stop_x) - stop_y) ** 2).mean())
            if stop < best:
                best, best_state, best_step = stop, {k: v.clone() for k, v in model.state_dict().items()}, step
    model.load_state_dict(best_state)

    def predict(x: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():
            return torch.cat([model(x[i : i + 4096]) for i in range(0, len(x), 4096)])

    # the relational test: the gripper moved onto the target, or onto a distractor, in every held-out frame
    objects = (held_x[:, 1:, TYPE_OBJECT] > 0.5).sum(dim=1)  # (F,) objects present, the target first
    onto_target, true_target = moved_gripper(held_x, torch.ones(len(held_x), dtype=torch.long))
    pick = torch.Generator().manual_seed(seed)
    distractor = 2 + (torch.rand(len(held_x), generator=pick) * (objects - 1)).long()  # slots 2 .. objects
    onto_distractor, true_distractor = moved_gripper(held_x, distractor)
    return {
        "stopped_at": best_step,
        **score(predict(held_x), held_y),
        "on_target": {"true": float(true_target.mean()), "pred": float(predict(onto_target).mean())},
        "on_distractor": {"true": float(true_distractor.mean()), "pred": float(predict(onto_distractor).mean())},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--env", default="SOLD/ReachDistinct-v0")
    parser.add_argument("--sizes", type=int, nargs="+", default=[150, 300, 600, 1200, 2400])
    parser.add_argument("--held-out", type=int, default=300)
    parser.add_argument("--steps", type=int, default=3000, help="Adam steps per fit")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, required=True, help="OUT.json and OUT.png")
    parser.add_argument("--cache", type=Path, help="an .npz of the played episodes: read if it exists, else written")
    args = parser.parse_args()
    if sorted(args.sizes) != args.sizes or args.sizes[0] < 10:
        raise SystemExit("--sizes must be increasing episode counts of at least 10")

    env = envs.make_env(args.env)
    num_objects, has_goal = envs.scene_layout(env)
    maker = StateSlots(num_objects, has_goal)
    pool = args.sizes[-1] + args.held_out
    start = time.time()
    if args.cache is not None and args.cache.exists():
        cached = np.load(args.cache)
        if cached["slots"].shape[0] < pool or str(cached["env"]) != args.env:
            raise SystemExit(f"{args.cache} holds {cached['slots'].shape[0]} episodes of {cached['env']}")
        episodes = list(zip(cached["slots"][:pool], cached["rewards"][:pool], strict=True))
    else:
        episodes = [play(env, maker, i) for i in range(pool)]
        if args.cache is not None:
            slots, rewards = (np.stack(a) for a in zip(*episodes, strict=True))
            np.savez_compressed(args.cache, slots=slots, rewards=rewards, env=args.env)
    env.close()
    played = round(time.time() - start, 1)
    print(json.dumps({"env": args.env, "episodes": pool, "play_seconds": played}), flush=True)

    def frames(ids: range) -> tuple[torch.Tensor, torch.Tensor]:
        slots = np.concatenate([episodes[i][0] for i in ids])
        return torch.from_numpy(slots), torch.from_numpy(np.concatenate([episodes[i][1] for i in ids]))

    held_x, held_y = frames(range(args.sizes[-1], pool))
    results = []
    for augment, size in itertools.product((False, True), args.sizes):
        x, y = frames(range(size))
        tick = time.time()
        line = {
            "episodes": size,
            "augment": "colours" if augment else "none",
            **fit(x, y, held_x, held_y, args.steps, args.seed, augment),
            "seconds": round(time.time() - tick, 1),
        }
        results.append(line)
        print(json.dumps(line), flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    record = {
        "env": args.env,
        "seeds": [SEED_BASE, SEED_BASE + pool - 1],
        "held_out_episodes": args.held_out,
        "kinds": "random, scripted, mixed by episode index mod 3 (R12's thirds)",
        "fit_steps": args.steps,
        "play_seconds": played,
        "fits": results,
    }
    args.out.with_suffix(".json").write_text(json.dumps(record, indent=2) + "\n")
    picture(results, args.env, args.out.with_suffix(".png"))


def picture(results: list[dict], env_id: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4))
    for augment, style in (("none", "o-"), ("colours", "s--")):
        rows = [r for r in results if r["augment"] == augment]
        sizes = [r["episodes"] for r in rows]
        axes[0].plot(sizes, [r["corr"] for r in rows], style, label=f"augment: {augment}")
        axes[1].plot(sizes, [r["pred_where_high"] for r in rows], style, label=f"augment: {augment}")
    truth = results[0]["true_where_high"]
    axes[1].axhline(truth, color="k", lw=0.8, ls=":", label=f"true ({truth:.2f})")
    axes[0].set_ylabel("held-out correlation")
    axes[1].set_ylabel(f"mean prediction where reward > {HIGH}")
    for ax in axes:
        ax.set_xscale("log")
        ax.set_xlabel("training episodes (scenes)")
        ax.legend(fontsize=8)
    fig.suptitle(f"{env_id}: a reward model on one frame's state slots, by the number of scenes", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
