"""Does the actor's imagined return come true? Its imagined action sequences replayed in the real env (issue 19).

A sold-state actor that improves its imagined return while its real return falls is exploiting the world
model's errors. ``imagined_vs_real`` measures that directly: from real contexts of recorded episodes (their
env seeds known), the actor imagines H steps as in training (sampled actions, R10's clip where the preset
has it); the env is then reset to the same seed, the recorded actions are replayed up to the context's last
frame (MuJoCo is deterministic, and the replayed rewards are checked against the recorded ones), and the
imagined actions are played open loop. The discounted reward over those H steps, imagined by the reward model
and real, is compared; the recorded episode's own next H actions (the oracle's, in the oracle's episodes)
are scored the same way for scale.

Used by ``results/actor_variance.py --reality-stride K``.
"""

from __future__ import annotations

import numpy as np
import torch

from sold_agent.agent import EpisodeState
from sold_agent.behavior.imagination import imagine
from sold_agent.world_model.state_slots import POSITION_SCALE

POSITION = slice(4, 7)  # a state slot's position features, 0.1 m per unit


def replay_then_play(
    agent, env, seed: int, recorded: np.ndarray, rewards: np.ndarray, upto: int, future: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Reset to ``seed``, step ``recorded[1 .. upto]`` (the actions leading to frames 1 .. upto), checking
    each reward against ``rewards``, then step every row of ``future`` (H, A) -> its real rewards (k,) and the
    real slots of frames upto + 1 .. upto + k (k, N, D), k < H where the episode ends first."""
    obs, info = env.reset(seed=seed)
    state = agent.observe(EpisodeState(), obs, True, info)
    for j in range(1, upto + 1):
        obs, reward, terminated, truncated, info = env.step(recorded[j])
        state = agent.observe(state, obs, False, info)
        if not np.isclose(reward, rewards[j], atol=1e-5):
            raise RuntimeError(f"replay of seed {seed} diverged at step {j}: reward {reward} against {rewards[j]}")
        if terminated or truncated:
            raise RuntimeError(f"replay of seed {seed} ended at step {j}, before frame {upto}")
    real = []
    for action in future:
        obs, reward, terminated, truncated, info = env.step(action)
        state = agent.observe(state, obs, False, info)
        real.append(float(reward))
        if terminated or truncated:
            break
    slots = torch.cat(state.history[upto + 1 :], dim=0).cpu().numpy()
    return np.asarray(real, np.float32), slots


@torch.no_grad()
def imagined_vs_real(agent, env, episodes: list[dict], seeds: list[int], stride: int, seed: int) -> dict[str, float]:
    """From every ``stride``-th window of C + H frames of each episode (slots (T, N, D), actions (T, A),
    rewards (T,) as ``state_diagnosis.play`` returns them, played on ``seeds``): the mean discounted imagined
    and real reward over H steps of the actor's sampled actions and of the episode's own next actions, their
    gap, the correlation across windows of the actor's imagined and real values, and the share of windows
    where the actor's imagined value is above the recorded actions' while its real one is below."""
    learn = agent.preset.learn
    c, h = learn.context, learn.horizon
    weights = learn.gamma ** np.arange(h)
    rows = []
    agent.eval()
    for episode, env_seed in zip(episodes, seeds, strict=True):
        starts = list(range(0, len(episode["slots"]) - (c + h) + 1, stride))
        if not starts:
            continue
        ctx = torch.as_tensor(np.stack([episode["slots"][s : s + c] for s in starts]), device=agent.device)
        acts = torch.as_tensor(np.stack([episode["actions"][s + 1 : s + c] for s in starts]), device=agent.device)
        devices = [agent.device] if agent.device.type == "cuda" else []
        with torch.random.fork_rng(devices=devices):  # the actor's samples from ``seed``; global streams untouched
            torch.manual_seed(seed + env_seed)
            rollout = imagine(
                agent.dynamics, agent.actor, ctx, acts, h, learn.actor_window, learn.clamp_actions, pathwise=False
            )
        imagined = agent.reward(rollout.slots, start=c).mean.squeeze(-1).cpu().numpy()  # (B, H)
        own = np.stack([episode["actions"][s + c : s + c + h] for s in starts])  # (B, H, A)
        acted = torch.cat([acts, torch.as_tensor(own, device=agent.device)], dim=1)
        predicted = agent.dynamics.rollout(ctx, acted, steps=h, num_context=c)
        own_imagined = agent.reward(torch.cat([ctx, predicted], dim=1), start=c).mean.squeeze(-1).cpu().numpy()
        actions = rollout.actions.cpu().numpy()
        for b, s in enumerate(starts):
            real, real_slots = replay_then_play(
                agent, env, env_seed, episode["actions"], episode["rewards"], s + c - 1, actions[b]
            )
            k = len(real)  # the same steps for both sides where the episode ends inside the horizon
            # the reward model on the real frames the imagined actions led to: splits the gap into dynamics
            # (imagined frames wrong) and reward model (real frames scored wrong)
            history = torch.cat([ctx[b], torch.as_tensor(real_slots, device=agent.device)], dim=0)[None]
            on_real = agent.reward(history, start=c).mean.squeeze(-1)[0].cpu().numpy()  # (k,)
            drift = np.linalg.norm(
                (rollout.slots[b, c : c + k, :2, POSITION].cpu().numpy() - real_slots[:, :2, POSITION]), axis=-1
            )  # (k, 2): gripper, target, in position units
            own_real = episode["rewards"][s + c : s + c + k]
            rows.append(
                (
                    float((weights[:k] * imagined[b, :k]).sum()),
                    float((weights[:k] * real).sum()),
                    float((weights[:k] * on_real).sum()),
                    float((weights[:k] * own_imagined[b, :k]).sum()),
                    float((weights[:k] * own_real).sum()),
                    float(drift[-1, 0]),
                    float(drift[-1, 1]),
                )
            )
    if not rows:
        raise ValueError(f"no window of {c + h} frames in the episodes")
    a_im, a_real, a_on_real, o_im, o_real, grip, target = (np.asarray(col) for col in zip(*rows, strict=True))
    cm = 100.0 * POSITION_SCALE
    return {
        "reality_windows": len(rows),
        "actor_imagined": float(a_im.mean()),
        "actor_real": float(a_real.mean()),
        "actor_gap": float((a_im - a_real).mean()),
        "actor_reward_model_on_real_frames": float(a_on_real.mean()),
        "actor_final_gripper_error_cm": float(grip.mean() * cm),
        "actor_final_target_error_cm": float(target.mean() * cm),
        "actor_imagined_real_correlation": float(np.corrcoef(a_im, a_real)[0, 1]) if len(rows) > 2 else float("nan"),
        "recorded_imagined": float(o_im.mean()),
        "recorded_real": float(o_real.mean()),
        "share_fooled": float(np.mean((a_im > o_im) & (a_real < o_real))),
    }
