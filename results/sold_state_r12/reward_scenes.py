"""How many scenes does a reward model need to find the odd one out? An offline study on state slots.

    python results/sold_state_r12/reward_scenes.py --env SOLD/ReachDistinct-v0 --out reward_scenes_distinct

Needs the agent's venv (torch) with matplotlib. It plays episodes of the task with R12's three kinds in turn
(random, the scripted oracle, per-step mixed; ``sold_agent.data.collect``) on seeds 8,000,000 on (disjoint
from training, the evaluation seeds 123-222, the probe's 5,000,000 and ``state_diagnosis.py``'s 7,000,000),
turns every frame into sold-state's slots, and fits a small transformer from one frame's slots to the reward
of reaching that frame, on the first 150, 300, ... training episodes. Every fit is scored on the same
held-out episodes (played after the training pool, so never fitted): Pearson correlation, and the mean
prediction where the true reward is above 1 (the gripper within about 3 cm of the target).

Two relational checks on every held-out frame: the gripper put at rest onto the target (true reward 2) and
onto a distractor drawn at random (true reward 2 exp(-20 d), d the distractor-target distance). A model that
found the odd one out predicts the first and not the second; one that learnt "a sphere under the gripper
pays" predicts both.

``--decoys``: one decoy episode per three training episodes, the oracle's reach to a distractor (the gripper
sits on a sphere that does not pay), which neither the agent's replay nor R12's seed episodes hold.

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
from typing import Any

import numpy as np
import torch
from torch import nn

from sold_agent import envs
from sold_agent.data.collect import episode_kind, scripted_action
from sold_agent.world_model.state_slots import POSITION_SCALE, TYPE_OBJECT, StateSlots

SEED_BASE = 8_000_000
DECOY_SEED_BASE = 8_500_000
COLOUR = slice(10, 13)  # the RGB features of a state slot (sold_agent.world_model.state_slots)
HIGH = 1.0  # a reward above this: the gripper within about 3 cm of the target (dense reward, two sim steps)


def play(env: Any, maker: StateSlots, index: int, decoy: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Episode ``index`` -> slots (T, N, 14) of the frames after each step and their rewards (T,). A decoy
    episode (seeds DECOY_SEED_BASE on) is the oracle's reach to a distractor drawn at reset: the gripper
    sits on a sphere that does not pay, the states R12's data lacks."""
    seed = (DECOY_SEED_BASE if decoy else SEED_BASE) + index
    kind = "scripted" if decoy else episode_kind("thirds", index)
    _, info = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    oracle = envs.scripted_policy(env)
    oracle.reset()
    space = env.action_space
    # a decoy's distractor (drawn only in decoy episodes, so that the others draw as they did before decoys)
    chosen = 1 + int(rng.integers(max(int(info["num_objects"]) - 1, 1))) if decoy else 0
    _, previous = maker(envs.scene_entities(info), None)
    slots, rewards = [], []
    done = False
    while not done:
        seen = {**info, "target_pos": info["object_pos"][chosen]} if decoy else info
        action = scripted_action(kind, oracle, seen, rng, space.low, space.high)
        if action is None:
            action = rng.uniform(space.low, space.high).astype(np.float32)
        _, reward, terminated, truncated, info = env.step(action)
        done = terminated or truncated
        frame, previous = maker(envs.scene_entities(info), previous)
        slots.append(frame)
        rewards.append(float(reward))
    return np.stack(slots), np.asarray(rewards, np.float32)


class RewardModel(nn.Module):
    """One frame's slots (B, N, 14) -> reward (B,): a [out] token and the slots through a transformer
    (by default 2 layers of width 64, the size of the small preset's SATs), then an MLP on the token."""

    def __init__(self, features: int, dim: int = 64, layers: int = 2) -> None:
        super().__init__()
        self.embed = nn.Linear(features, dim)
        self.token = nn.Parameter(torch.zeros(1, 1, dim))
        layer = nn.TransformerEncoderLayer(dim, 4, 2 * dim, dropout=0.0, batch_first=True, norm_first=True)
        self.body = nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)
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


def fit(
    x: torch.Tensor,
    y: torch.Tensor,
    held_x: torch.Tensor,
    held_y: torch.Tensor,
    steps: int,
    seed: int,
    augment: bool,
    stop: torch.Tensor | None = None,
    lr: float = 1e-3,
    warmup: int = 0,
    width: int = 64,
    layers: int = 2,
) -> dict[str, Any]:
    """Fit on (x, y) and score on held. The stopping step is picked on the frames flagged in ``stop`` (B,), or,
    without it, on the first tenth of the frames (the first tenth of the episodes). Adam at ``lr`` after a
    linear warm-up of ``warmup`` steps; the curve (mean training loss of each 100 steps, the stopping set's
    loss after them) is returned with the scores."""
    generator = torch.Generator().manual_seed(seed)
    torch.manual_seed(seed)
    if stop is None:
        stop = torch.zeros(len(x), dtype=torch.bool)
        stop[: len(x) // 10] = True
    stop_x, stop_y, x, y = x[stop], y[stop], x[~stop], y[~stop]
    model = RewardModel(x.shape[-1], width, layers)
    optimiser = torch.optim.Adam(model.parameters(), lr=lr)
    ramp = torch.optim.lr_scheduler.LambdaLR(optimiser, lambda k: min(1.0, (k + 1) / warmup) if warmup else 1.0)
    best, best_state, best_step = float("inf"), None, 0
    curve, running = [], 0.0
    for step in range(1, steps + 1):
        batch = torch.randint(len(x), (256,), generator=generator)
        inputs = colour_map(x[batch], generator) if augment else x[batch]
        loss = ((model(inputs) - y[batch]) ** 2).mean()
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        ramp.step()
        running += loss.item()
        if step % 100 == 0:
            with torch.no_grad():
                held = float(((model(stop_x) - stop_y) ** 2).mean())
            curve.append({"step": step, "train_loss": round(running / 100, 5), "stop_loss": round(held, 5)})
            running = 0.0
            if held < best:
                best, best_state, best_step = held, {k: v.clone() for k, v in model.state_dict().items()}, step
    model.load_state_dict(best_state)

    def predict(x: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():
            return torch.cat([model(x[i : i + 4096]) for i in range(0, len(x), 4096)])

    # the relational test: the gripper moved onto the target, or onto a distractor, in every held-out frame
    objects = (held_x[:, 1:, TYPE_OBJECT] > 0.5).sum(dim=1)  # (F,) objects present, the target first
    onto_target, true_target = moved_gripper(held_x, torch.ones(len(held_x), dtype=torch.long))
    pick = torch.Generator().manual_seed(seed)
    distractor = 2 + (torch.rand(len(held_x), generator=pick) * (objects - 1)).long()  # slots 2 .. objects
    some = objects >= 2  # frames with a distractor (every frame of the Distinct tasks)
    onto_distractor, true_distractor = moved_gripper(held_x[some], distractor[some])
    return {
        "stopped_at": best_step,
        "stop_frames": len(stop_x),
        "curve": curve,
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
    parser.add_argument(
        "--cache",
        type=Path,
        help="an .npz of the played episodes: read if it exists, else written (decoys: beside it, *_decoys.npz)",
    )
    parser.add_argument("--augment", nargs="+", choices=("none", "colours"), default=["none", "colours"])
    parser.add_argument(
        "--stop-set",
        choices=("first", "spread"),
        default="first",
        help="the frames that pick the stopping step: "
        "the first tenth of the training episodes, or every tenth episode (decoys included)",
    )
    parser.add_argument(
        "--decoys",
        action="store_true",
        help="add a decoy episode per three training episodes (the oracle's reach to a distractor, seeds 8,500,000 on)",
    )
    parser.add_argument("--lr", type=float, default=1e-3, help="Adam's rate after the warm-up")
    parser.add_argument("--warmup", type=int, default=0, help="linear warm-up steps (0: none)")
    parser.add_argument("--width", type=int, default=64, help="the transformer's width (the small SATs': 64)")
    parser.add_argument("--layers", type=int, default=2, help="the transformer's layers (the small SATs': 2)")
    args = parser.parse_args()
    if args.lr <= 0 or args.warmup < 0 or args.width % 4 or args.width <= 0 or args.layers < 1:
        raise SystemExit("--lr must be > 0, --warmup >= 0, --width a positive multiple of 4 heads, --layers >= 1")
    if sorted(args.sizes) != args.sizes or args.sizes[0] < 10:
        raise SystemExit("--sizes must be increasing episode counts of at least 10")
    if args.steps < 100:
        raise SystemExit("--steps must be >= 100 (the stopping step is chosen every 100)")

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
    decoys = []
    if args.decoys:
        wanted = round(args.sizes[-1] / 3)
        stash = None if args.cache is None else args.cache.with_name(args.cache.stem + "_decoys.npz")
        if stash is not None and stash.exists():
            cached = np.load(stash)
            if cached["slots"].shape[0] < wanted or str(cached["env"]) != args.env:
                raise SystemExit(f"{stash} holds {cached['slots'].shape[0]} decoy episodes of {cached['env']}")
            decoys = list(zip(cached["slots"][:wanted], cached["rewards"][:wanted], strict=True))
        else:
            decoys = [play(env, maker, i, decoy=True) for i in range(wanted)]
            if stash is not None:
                slots, rewards = (np.stack(a) for a in zip(*decoys, strict=True))
                np.savez_compressed(stash, slots=slots, rewards=rewards, env=args.env)
    env.close()
    played = round(time.time() - start, 1)
    print(json.dumps({"env": args.env, "episodes": pool, "play_seconds": played}), flush=True)

    def frames(ids: range, extra: int = 0) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The frames of episodes ``ids``, then of the first ``extra`` decoy episodes, and the flags of the
        frames of every tenth of these episodes (the stopping set of ``--stop-set spread``)."""
        chosen = [episodes[i] for i in ids] + decoys[:extra]
        slots = np.concatenate([e[0] for e in chosen])
        tenth = np.concatenate([np.full(len(e[1]), k % 10 == 0) for k, e in enumerate(chosen)])
        rewards = np.concatenate([e[1] for e in chosen])
        return torch.from_numpy(slots), torch.from_numpy(rewards), torch.from_numpy(tenth)

    held_x, held_y, _ = frames(range(args.sizes[-1], pool))
    results = []
    for mode, size in itertools.product(args.augment, args.sizes):
        augment = mode == "colours"
        extra = round(size / 3) if args.decoys else 0
        x, y, tenth = frames(range(size), extra)
        tick = time.time()
        line = {
            "episodes": size,
            "decoy_episodes": extra,
            "augment": mode,
            **fit(
                x,
                y,
                held_x,
                held_y,
                args.steps,
                args.seed,
                augment,
                tenth if args.stop_set == "spread" else None,
                args.lr,
                args.warmup,
                args.width,
                args.layers,
            ),
            "seconds": round(time.time() - tick, 1),
        }
        results.append(line)
        print(json.dumps({k: v for k, v in line.items() if k != "curve"}), flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    record = {
        "env": args.env,
        "seeds": [SEED_BASE, SEED_BASE + pool - 1],
        "held_out_episodes": args.held_out,
        "kinds": "random, scripted, mixed by episode index mod 3 (R12's thirds)",
        "fit_steps": args.steps,
        "stop_set": args.stop_set,
        "model": {"width": args.width, "layers": args.layers, "lr": args.lr, "warmup": args.warmup},
        "play_seconds": played,
        "fits": results,
    }
    args.out.with_suffix(".json").write_text(json.dumps(record, indent=2) + "\n")
    picture(results, args.env, args.out.with_suffix(".png"))
    curves(results, args.env, args.out.with_name(args.out.name + "_curves.png"))


def picture(results: list[dict], env_id: str, path: Path) -> None:
    """Held-out correlation, the mean prediction where the reward is high, and the relational check (the
    gripper put onto the target, or onto a distractor), against the number of training episodes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    for augment, style in (("none", "o-"), ("colours", "s--")):
        rows = [r for r in results if r["augment"] == augment]
        if not rows:
            continue
        sizes = [r["episodes"] for r in rows]
        axes[0].plot(sizes, [r["corr"] for r in rows], style, label=f"augment: {augment}")
        axes[1].plot(sizes, [r["pred_where_high"] for r in rows], style, label=f"augment: {augment}")
        axes[2].plot(
            sizes, [r["on_target"]["pred"] for r in rows], style, color="C2", label=f"on the target ({augment})"
        )
        axes[2].plot(
            sizes, [r["on_distractor"]["pred"] for r in rows], style, color="C3", label=f"on a distractor ({augment})"
        )
    truth = results[0]["true_where_high"]
    axes[1].axhline(truth, color="k", lw=0.8, ls=":", label=f"true ({truth:.2f})")
    axes[2].axhline(results[0]["on_target"]["true"], color="C2", lw=0.8, ls=":", label="true, on the target")
    axes[2].axhline(results[0]["on_distractor"]["true"], color="C3", lw=0.8, ls=":", label="true, on a distractor")
    axes[0].set_ylabel("held-out correlation")
    axes[1].set_ylabel(f"mean prediction where reward > {HIGH}")
    axes[2].set_ylabel("mean prediction, gripper moved onto ...")
    for ax in axes:
        ax.set_xscale("log")
        ax.set_xlabel("training episodes (scenes)")
        ax.legend(fontsize=7)
    fig.suptitle(f"{env_id}: a reward model on one frame's state slots, by the number of scenes", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def curves(results: list[dict], env_id: str, path: Path) -> None:
    """Every fit's training loss and stopping-set loss against the Adam step, the chosen step marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 3.6))
    for k, r in enumerate(results):
        steps = [c["step"] for c in r["curve"]]
        label = f"{r['episodes']} ep., {r.get('decoy_episodes', 0)} decoys, augment {r['augment']}"
        ax.plot(steps, [c["train_loss"] for c in r["curve"]], color=f"C{k}", lw=0.8, ls="--")
        ax.plot(steps, [c["stop_loss"] for c in r["curve"]], color=f"C{k}", lw=1.2, label=label)
        ax.axvline(r["stopped_at"], color=f"C{k}", lw=0.6, ls=":")
    ax.set_yscale("log")
    ax.set_xlabel("Adam step")
    ax.set_ylabel("MSE (solid: stopping set; dashed: training)")
    ax.legend(fontsize=7)
    ax.set_title(f"{env_id}: the reward fits' curves (dotted: the step kept)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
