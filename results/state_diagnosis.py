"""What a sold-state run's world model and actor get right, on the task's own scenes (issue 19, item 2).

    python results/state_diagnosis.py RUN --episodes 12 --out RUN/state_diagnosis.png

Needs the agent's venv (torch) with matplotlib, and a `sold-agent train --autoencoder state` run (its
checkpoints/latest.pt). It plays three kinds of episodes on seeds ``--seed`` on (default 7,000,000, disjoint
from training and from the evaluation seeds 123-222): the task's scripted oracle (which reaches and pushes the
target), uniform random actions, and the run's own policy (mean actions). On them it measures, with the run's models:

1. **dynamics**: open-loop error (cm) of the predicted positions of the gripper, the target object and the
   other objects, per imagined step, from every window of context C + horizon H on the true actions; split
   into windows where the target moves (more than 1 cm: contact) and where it rests. Also the share of the
   slot loss that the target's position features carry, and how often the target leaves the table.
2. **reward**: the reward model's prediction against the true reward (correlation, RMSE), binned by the
   gripper-target distance and by the target-goal distance.
3. **imagination**: from every real context, the actor imagines H steps; how close the imagined gripper gets to
   the target (min distance, the share of rollouts that come within 5 cm), against where it started.
4. **actor gradient**: at the oracle's states, the gradient of the imagined discounted reward over H steps
   (actor means after the first step) with respect to the first action, against the oracle's action (cosine),
   and the actor's own mean action against it.
5. **action ranking**: from the oracle's real contexts, the imagined λ-return R_0 (the run's reward model and
   critic, as the actor's loss sees it) of three H-step action sequences: the oracle's own next actions
   (open loop), the actor's samples, and uniform random actions. If the world model does not rank the oracle's
   actions above the actor's, no actor estimator can find them in imagination.

Prints one JSON object (written also to OUT with the suffix .json) and draws one PNG. Positions are read from
the state slots' position features (``sold_agent.world_model.state_slots``: 0.1 m per unit).
"""

from __future__ import annotations

import argparse
import itertools
import json
from pathlib import Path

import numpy as np
import torch

from sold_agent import envs
from sold_agent.agent import EpisodeState
from sold_agent.behavior.imagination import frozen, imagine
from sold_agent.behavior.returns import lambda_returns
from sold_agent.train.evaluate import load_agent
from sold_agent.world_model.state_slots import POSITION_SCALE, WORKSPACE_CENTRE
from sold_envs.core.scene import TABLE_TOP_Z

POSITION = slice(4, 7)  # the position features of a state slot
CM = 100.0 * POSITION_SCALE  # cm per position unit
KINDS = ("oracle", "random", "policy")
CONTACT_CM = 1.0  # a window in which the target moves more than this is a contact window
NEAR_CM = 5.0
# a block's centre below the table top has left the table (a block at rest is 4.5 cm above it)
OFF_TABLE_CM = 100.0 * (TABLE_TOP_Z - WORKSPACE_CENTRE[2])


def play(agent, env, kind: str, seed: int) -> dict[str, np.ndarray]:
    """One episode -> slots (T, N, D), actions (T, A) with actions[j] leading to frame j (0 at frame 0),
    rewards (T,) with rewards[j] received on reaching frame j, the oracle's action at every frame (T, A) and
    the final-step success."""
    oracle = envs.scripted_policy(env)
    obs, info = env.reset(seed=seed)
    oracle.reset()
    rng = np.random.default_rng(seed)
    state = agent.observe(EpisodeState(), obs, True, info)
    dim = env.action_space.shape[0]
    actions, rewards, advised = [np.zeros(dim, np.float32)], [0.0], []
    done = False
    while not done:
        advice = np.asarray(oracle(info), np.float32)
        advised.append(advice)
        if kind == "oracle":
            action = advice
        elif kind == "random":
            action = rng.uniform(-1.0, 1.0, dim).astype(np.float32)
        else:
            action = agent.act(state, "eval")
        obs, reward, terminated, truncated, info = env.step(action)
        state = agent.observe(state, obs, False, info)
        actions.append(action)
        rewards.append(float(reward))
        done = terminated or truncated
    success = bool(info.get("success", False))
    advised.append(np.asarray(oracle(info), np.float32))
    slots = torch.cat(state.history, dim=0).cpu().numpy()  # (T, N, D)
    return {
        "slots": slots,
        "actions": np.stack(actions),
        "rewards": np.asarray(rewards, np.float32),
        "advised": np.stack(advised),
        "success": success,
    }


def positions(slots: np.ndarray | torch.Tensor) -> np.ndarray:
    """(..., N, D) -> (..., N, 3) positions in cm."""
    return np.asarray(slots[..., POSITION]) * CM


def windows(episode: dict[str, np.ndarray], length: int) -> list[int]:
    return list(range(0, len(episode["slots"]) - length + 1))


@torch.no_grad()
def dynamics_errors(agent, episodes: list[dict], context: int, horizon: int, goal: bool) -> dict[str, object]:
    """Open-loop position errors (cm) per imagined step, for contact and rest windows."""
    out: dict[str, list] = {f"{w}_{e}": [] for w in ("contact", "rest") for e in ("gripper", "target", "others")}
    target_share, off_table = [], 0
    for episode in episodes:
        pos = positions(episode["slots"])
        off_table += int((pos[:, 1, 2] < OFF_TABLE_CM).any())
        for s in windows(episode, context + horizon):
            window = torch.as_tensor(episode["slots"][None, s : s + context + horizon], device=agent.device)
            acts = torch.as_tensor(episode["actions"][None, s + 1 : s + context + horizon], device=agent.device)
            predicted = agent.dynamics.rollout(window, acts, steps=horizon, num_context=context)
            truth = window[:, context:]
            error = (predicted - truth) ** 2  # (1, H, N, D)
            target_share.append(float(error[..., 1, POSITION].sum() / error.sum().clamp_min(1e-12)))
            dist = np.linalg.norm(positions(predicted[0].cpu()) - positions(truth[0].cpu()), axis=-1)  # (H, N)
            moved = np.linalg.norm(pos[s + context + horizon - 1, 1] - pos[s + context - 1, 1]) > CONTACT_CM
            which = "contact" if moved else "rest"
            objects = dist[:, 2 : dist.shape[1] - int(goal)]
            out[f"{which}_gripper"].append(dist[:, 0])
            out[f"{which}_target"].append(dist[:, 1])
            out[f"{which}_others"].append(objects.mean(axis=1))
    summary: dict[str, object] = {
        key: (np.mean(rows, axis=0).round(3).tolist() if rows else None) for key, rows in out.items()
    }
    summary["windows"] = {w: len(out[f"{w}_target"]) for w in ("contact", "rest")}
    summary["target_position_share_of_slot_loss"] = float(np.mean(target_share))
    summary["episodes_with_target_off_the_table"] = off_table
    return summary


@torch.no_grad()
def reward_fit(agent, episodes: list[dict], goal: bool) -> dict[str, object]:
    """The reward model against the true reward, and binned by gripper-target and target-goal distance."""
    predicted, true, grip_target, target_goal = [], [], [], []
    for episode in episodes:
        slots = torch.as_tensor(episode["slots"][None], device=agent.device)
        predicted.append(agent.reward(slots).mean[0, 1:, 0].cpu().numpy())
        true.append(episode["rewards"][1:])
        pos = positions(episode["slots"][1:])
        grip_target.append(np.linalg.norm(pos[:, 0] - pos[:, 1], axis=-1))
        target_goal.append(np.linalg.norm(pos[:, 1] - pos[:, -1], axis=-1) if goal else np.zeros(len(pos)))
    p, t = np.concatenate(predicted), np.concatenate(true)
    result: dict[str, object] = {
        "correlation": float(np.corrcoef(p, t)[0, 1]) if p.std() > 0 and t.std() > 0 else None,
        "rmse": float(np.sqrt(np.mean((p - t) ** 2))),
        "true_mean": float(t.mean()),
    }
    for name, distance in (("by_gripper_target_cm", grip_target), ("by_target_goal_cm", target_goal)):
        d = np.concatenate(distance)
        if not d.any():
            continue
        edges = [0, 3, 6, 10, 15, 25, 1e9]
        bins = []
        for lo, hi in itertools.pairwise(edges):
            inside = (d >= lo) & (d < hi)
            if inside.any():
                bins.append({"from_cm": lo, "to_cm": hi if hi < 1e9 else None, "frames": int(inside.sum()),
                             "true": float(t[inside].mean()), "predicted": float(p[inside].mean())})  # fmt: skip
        result[name] = bins
    return result


@torch.no_grad()
def imagined_reach(agent, episodes: list[dict], context: int, horizon: int) -> dict[str, object]:
    """How close the actor's imagined rollouts bring the gripper to the target, from every real context."""
    learn = agent.preset.learn
    start, closest, near = [], [], []
    for episode in episodes:
        for s in windows(episode, context):
            ctx = torch.as_tensor(episode["slots"][None, s : s + context], device=agent.device)
            acts = torch.as_tensor(episode["actions"][None, s + 1 : s + context], device=agent.device)
            rollout = imagine(agent.dynamics, agent.actor, ctx, acts, horizon, learn.actor_window, learn.clamp_actions)
            pos = positions(rollout.slots[0].cpu())
            distance = np.linalg.norm(pos[:, 0] - pos[:, 1], axis=-1)
            start.append(distance[context - 1])
            closest.append(distance[context:].min())
            near.append(distance[context:].min() < NEAR_CM)
    return {
        "rollouts": len(start),
        "start_distance_cm": float(np.mean(start)),
        "min_imagined_distance_cm": float(np.mean(closest)),
        "share_within_5cm": float(np.mean(near)),
        "share_closer_than_start": float(np.mean(np.asarray(closest) < np.asarray(start))),
    }


def actor_gradient(agent, episodes: list[dict], context: int, horizon: int) -> dict[str, object]:
    """At the oracle's states: d(imagined discounted reward)/d(first action) and the actor's mean action,
    each against the oracle's action (cosine over the action vector)."""
    learn = agent.preset.learn
    gamma = learn.gamma
    grad_cos, actor_cos, norms = [], [], []
    agent.eval()
    with frozen(agent.dynamics, agent.reward, agent.actor):
        for episode in episodes:
            for s in windows(episode, context + 1):
                ctx = torch.as_tensor(episode["slots"][None, s : s + context], device=agent.device)
                acts = torch.as_tensor(episode["actions"][None, s + 1 : s + context], device=agent.device)
                advice = torch.as_tensor(episode["advised"][s + context - 1], device=agent.device)
                mean = agent.actor(ctx, start=context - 1).mean[0, 0].detach()
                first = mean.clone().requires_grad_(True)
                z, acted = ctx, torch.cat([acts, first[None, None]], dim=1)
                total = torch.zeros((), device=agent.device)
                for k in range(horizon):
                    if k > 0:
                        seen = z.detach()[:, -learn.actor_window :] if learn.actor_window > 0 else z.detach()
                        action = agent.actor(seen, start=seen.shape[1] - 1).mean[:, :1]
                        acted = torch.cat([acted, action.clamp(-1, 1) if learn.clamp_actions else action], dim=1)
                    z = torch.cat([z, agent.dynamics.rollout(z, acted, steps=1, num_context=z.shape[1])], dim=1)
                    total = total + gamma**k * agent.reward(z[:, -1:]).mean[0, 0, 0]
                (grad,) = torch.autograd.grad(total, first)
                norms.append(float(grad.norm()))
                if float(grad.norm()) > 0 and float(advice.norm()) > 0:
                    grad_cos.append(float(torch.nn.functional.cosine_similarity(grad, advice, dim=0)))
                if float(mean.norm()) > 0 and float(advice.norm()) > 0:
                    actor_cos.append(float(torch.nn.functional.cosine_similarity(mean, advice, dim=0)))
    return {
        "states": len(norms),
        "gradient_norm_median": float(np.median(norms)),
        "gradient_cosine_to_oracle_mean": float(np.mean(grad_cos)),
        "gradient_share_pointing_with_oracle": float(np.mean(np.asarray(grad_cos) > 0)),
        "actor_mean_cosine_to_oracle_mean": float(np.mean(actor_cos)),
    }


@torch.no_grad()
def action_ranking(agent, episodes: list[dict], context: int, horizon: int, seed: int) -> dict[str, object]:
    """From every oracle window of C + H frames: the imagined λ-return R_0 (reward model and critic) of the
    oracle's next H actions, of the actor's samples and of uniform random actions, all from the same real
    context; with the oracle's true discounted reward over those H steps for scale."""
    learn = agent.preset.learn
    ctx, ctx_acts, oracle_acts, true = [], [], [], []
    weights = learn.gamma ** np.arange(horizon)
    for episode in episodes:
        for s in windows(episode, context + horizon):
            ctx.append(episode["slots"][s : s + context])
            ctx_acts.append(episode["actions"][s + 1 : s + context])
            oracle_acts.append(episode["actions"][s + context : s + context + horizon])
            true.append(float((weights * episode["rewards"][s + context : s + context + horizon]).sum()))
    as_tensor = lambda rows: torch.as_tensor(np.stack(rows), device=agent.device)  # noqa: E731
    ctx_t, acts_t, oracle_t = as_tensor(ctx), as_tensor(ctx_acts), as_tensor(oracle_acts)
    generator = torch.Generator(device="cpu").manual_seed(seed)
    random_t = (torch.rand(oracle_t.shape, generator=generator) * 2 - 1).to(agent.device)

    discount = torch.as_tensor(weights, dtype=torch.float32, device=agent.device)

    def value(slots: torch.Tensor) -> tuple[np.ndarray, float]:
        """-> R_0 per window (B,), and the mean discounted imagined reward over the H steps alone."""
        rewards = agent.reward(slots, start=context).mean.squeeze(-1)  # (B, H)
        values = agent.critic(slots, start=context).mean.squeeze(-1)
        ret = lambda_returns(rewards, values, learn.gamma, learn.lam)[:, 0]
        return ret.cpu().numpy(), float((rewards * discount).sum(-1).mean())

    agent.eval()
    returns, reward_sums = {}, {}
    for name, future in (("oracle", oracle_t), ("random", random_t)):
        acted = torch.cat([acts_t, future], dim=1)  # (B, C − 1 + H, A)
        predicted = agent.dynamics.rollout(ctx_t, acted, steps=horizon, num_context=context)
        returns[name], reward_sums[name] = value(torch.cat([ctx_t, predicted], dim=1))
    devices = [agent.device] if agent.device.type == "cuda" else []
    with torch.random.fork_rng(devices=devices):  # the actor's samples from ``seed``; the global streams untouched
        torch.manual_seed(seed)
        rollout = imagine(
            agent.dynamics, agent.actor, ctx_t, acts_t, horizon, learn.actor_window, learn.clamp_actions, pathwise=False
        )
    returns["actor"], reward_sums["actor"] = value(rollout.slots)
    return {
        "windows": len(true),
        "oracle_true_discounted_reward": float(np.mean(true)),
        **{f"imagined_discounted_reward_{name}": r for name, r in reward_sums.items()},
        **{f"imagined_return_{name}": float(r.mean()) for name, r in returns.items()},
        "share_oracle_above_actor": float(np.mean(returns["oracle"] > returns["actor"])),
        "share_oracle_above_random": float(np.mean(returns["oracle"] > returns["random"])),
        "share_actor_above_random": float(np.mean(returns["actor"] > returns["random"])),
    }


def draw(result: dict, out: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(14, 3.8), dpi=110)
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 3)
    for kind, style in (("oracle", "-"), ("random", "--")):
        dyn = result[kind]["dynamics"]
        for key, colour in (("contact_target", "tab:red"), ("rest_target", "tab:orange"), ("rest_gripper", "k")):
            if dyn[key]:
                axes[0].plot(range(1, len(dyn[key]) + 1), dyn[key], style, color=colour, label=f"{kind}: {key}")
    axes[0].set(xlabel="imagined step", ylabel="position error (cm)", title="open-loop dynamics")
    axes[0].legend(fontsize=6)
    for kind, colour in zip(KINDS, ("tab:green", "tab:gray", "tab:blue"), strict=True):
        bins = result[kind]["reward"].get("by_gripper_target_cm", [])
        x = [b["from_cm"] for b in bins]
        axes[1].plot(x, [b["true"] for b in bins], "o-", color=colour, label=f"{kind}: true")
        axes[1].plot(x, [b["predicted"] for b in bins], "x--", color=colour, label=f"{kind}: predicted")
    axes[1].set(xlabel="gripper-target distance from (cm)", ylabel="reward", title="reward model")
    axes[1].legend(fontsize=6)
    labels = list(KINDS)
    axes[2].bar(labels, [result[k]["imagination"]["share_within_5cm"] for k in labels], color="tab:purple")
    axes[2].set(ylim=(0, 1), ylabel="share of imagined rollouts", title="imagined gripper within 5 cm of target")
    fig.suptitle(f"{result['run']} (step {result['step']}): {result['episodes_per_kind']} episodes per kind")
    fig.tight_layout()
    fig.savefig(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path)
    parser.add_argument("--episodes", type=int, default=12, help="episodes per kind")
    parser.add_argument("--seed", type=int, default=7_000_000)
    parser.add_argument("--out", type=Path, help="PNG (default RUN/state_diagnosis.png); the JSON goes beside it")
    args = parser.parse_args()
    if args.episodes < 1:
        raise SystemExit("--episodes must be >= 1")
    try:
        import matplotlib  # noqa: F401  (checked first: the PNG is drawn after minutes of work)
    except ImportError:
        raise SystemExit("the PNG needs matplotlib in the agent's venv: pip install matplotlib") from None
    torch.manual_seed(args.seed)
    agent, config = load_agent(args.run)
    if config["learn"]["autoencoder"] != "state":
        raise SystemExit(f"{args.run} is not a state-slot run (--autoencoder state)")
    env = envs.make_env(config["env"])
    agent.attach_env(env)
    _, goal = envs.scene_layout(env)
    learn = agent.preset.learn
    c, h = learn.context, learn.horizon
    result: dict[str, object] = {"run": str(args.run), "env": config["env"], "step": config["step"],
                                 "episodes_per_kind": args.episodes, "seeds_from": args.seed}  # fmt: skip
    try:
        for index, kind in enumerate(KINDS):
            episodes = [play(agent, env, kind, args.seed + 1000 * index + e) for e in range(args.episodes)]
            entry = {
                "success_final": float(np.mean([e["success"] for e in episodes])),
                "return": float(np.mean([e["rewards"].sum() for e in episodes])),
                "dynamics": dynamics_errors(agent, episodes, c, h, goal),
                "reward": reward_fit(agent, episodes, goal),
                "imagination": imagined_reach(agent, episodes, c, h),
            }
            if kind == "oracle":
                entry["actor_gradient"] = actor_gradient(agent, episodes, c, h)
                entry["action_ranking"] = action_ranking(agent, episodes, c, h, args.seed)
            result[kind] = entry
            print(f"{kind}: done", flush=True)
    finally:
        env.close()
    out = args.out or args.run / "state_diagnosis.png"
    out.with_suffix(".json").write_text(json.dumps(result, indent=1) + "\n")
    draw(result, out)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
