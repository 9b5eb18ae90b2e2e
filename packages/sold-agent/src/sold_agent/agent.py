"""SOLDAgent: autoencoder + dynamics + reward model + actor-critic, their optimisers, one update, acting.

The update follows agent.md §7 in order: autoencoder fine-tuning, dynamics loss, reward loss, EMA target,
imagination, actor loss, critic loss; five Adam optimisers with their own learning rates, global-norm clips
and a linear warm-up.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from sold_agent.behavior.actor import Actor
from sold_agent.behavior.critic import EMATarget, TwoHotModel
from sold_agent.behavior.imagination import frozen, imagine
from sold_agent.behavior.losses import actor_loss, critic_loss
from sold_agent.behavior.returns import discount_weights, lambda_returns
from sold_agent.config import DynamicsConfig, Preset, SATConfig
from sold_agent.data.offline import to_float_images
from sold_agent.data.replay import Window
from sold_agent.nn.normalize import ReturnNormalizer
from sold_agent.world_model.cnn_autoencoder import CNNAutoencoder
from sold_agent.world_model.dynamics import OCVPSeq
from sold_agent.world_model.savi.model import SAVi

GROUPS = ("autoencoder", "dynamics", "reward", "actor", "critic")


def model_sizes(preset: Preset) -> tuple[DynamicsConfig, SATConfig]:
    """The w/o-OCE baseline uses token dim 512 and FFN 1024 everywhere (A8); SOLD the preset's sizes."""
    if preset.learn.autoencoder == "cnn":
        return (
            dataclasses.replace(preset.dynamics, dim=512, ffn=1024),
            dataclasses.replace(preset.sat, dim=512, ffn=1024, head_hidden=1024),
        )
    return preset.dynamics, preset.sat


@dataclass
class EpisodeState:
    """What acting carries through an episode: the slot history, one (1, N, D) entry per frame."""

    history: list[torch.Tensor] = field(default_factory=list)


class SOLDAgent(nn.Module):
    def __init__(self, preset: Preset, action_dim: int, device: torch.device | str = "cpu") -> None:
        super().__init__()
        self.preset, self.action_dim = preset, action_dim
        learn = preset.learn
        if learn.autoencoder == "cnn":
            self.autoencoder: nn.Module = CNNAutoencoder(preset.savi.image_size)
            slot_dim = CNNAutoencoder.slot_dim
        else:
            self.autoencoder = SAVi(preset.savi)
            slot_dim = preset.savi.slot_dim
        dyn, sat = model_sizes(preset)
        self.dynamics = OCVPSeq(
            slot_dim, action_dim, dyn.dim, dyn.heads, dyn.layers, dyn.ffn, dyn.max_length, dyn.dropout
        )
        sat_args = {
            "slot_dim": slot_dim,
            "dim": sat.dim,
            "heads": sat.heads,
            "layers": sat.layers,
            "ffn": sat.ffn,
            "registers": sat.registers,
            "head_hidden": sat.head_hidden,
        }
        self.reward = TwoHotModel(**sat_args)
        self.critic = TwoHotModel(**sat_args)
        self.actor = Actor(action_dim=action_dim, **sat_args)
        self.to(device)
        self.device = torch.device(device)
        self.critic_target = EMATarget(self.critic, learn.ema_decay)
        self.normalizer = ReturnNormalizer()
        rates = {
            "autoencoder": learn.lr_autoencoder,
            "dynamics": learn.lr_dynamics,
            "reward": learn.lr_reward,
            "actor": learn.lr_actor,
            "critic": learn.lr_critic,
        }
        self.base_lr = rates
        self.clips = {
            "autoencoder": learn.clip_autoencoder,
            "dynamics": learn.clip_dynamics,
            "reward": learn.clip_reward,
            "actor": learn.clip_actor,
            "critic": learn.clip_critic,
        }
        self.optimizers = {g: torch.optim.Adam(getattr(self, g).parameters(), lr=rates[g]) for g in GROUPS}
        self.steps = dict.fromkeys(GROUPS, 0)  # gradient steps per optimiser (warm-up counters)
        self.updates = 0
        self.register_buffer("weights", discount_weights(learn.horizon, learn.gamma).to(device), persistent=False)

    # ---------------------------------------------------------------- one update

    def _step(self, group: str, loss: torch.Tensor) -> float:
        """Backward, clip, warm-up LR, Adam step for one parameter group -> grad norm after clipping."""
        optimizer = self.optimizers[group]
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        params = [p for p in getattr(self, group).parameters() if p.grad is not None]
        norm = float(torch.nn.utils.clip_grad_norm_(params, self.clips[group])) if params else 0.0
        warmup = self.preset.learn.warmup_steps
        scale = min(1.0, (self.steps[group] + 1) / warmup) if warmup > 0 else 1.0  # first step above 0
        for param_group in optimizer.param_groups:
            param_group["lr"] = self.base_lr[group] * scale
        optimizer.step()
        self.steps[group] += 1
        return min(norm, self.clips[group])

    def train_step(self, window: Window) -> dict[str, float]:
        """One SOLD update on a replay window (obs (B, T, H, W, 3) uint8 etc., T = context + horizon)."""
        learn = self.preset.learn
        c, h = learn.context, learn.horizon
        images = to_float_images(torch.as_tensor(window.obs, device=self.device))  # (B, T, 3, H, W)
        actions = torch.as_tensor(window.action, device=self.device)
        rewards = torch.as_tensor(window.reward, device=self.device)
        is_first = torch.as_tensor(window.is_first, device=self.device)
        if images.shape[1] != c + h:
            raise ValueError(f"windows of {c + h} steps expected, got {images.shape[1]}")
        metrics: dict[str, float] = {}
        self.train()

        # 1. autoencoder pass and fine-tuning; no other loss reaches it
        if learn.finetune_autoencoder:
            out = self.autoencoder(images)
            metrics["gradients/autoencoder"] = self._step("autoencoder", out.loss)
        else:
            with torch.no_grad():
                out = self.autoencoder(images)
        metrics["train/reconstruction_loss"] = out.loss.item()
        slots = out.slots.detach()

        # 2. dynamics: slot loss + image loss through the decoder without decoder weight gradients (A9)
        predicted = self.dynamics.rollout(slots, actions[:, 1:], steps=h, num_context=c)
        slot_loss = F.mse_loss(predicted, slots[:, c:])
        bn_mode = self.autoencoder.training
        self.autoencoder.eval()  # BatchNorm statistics (CNN autoencoder) are not updated by predictions
        with frozen(self.autoencoder):
            decoded = self.autoencoder.decode(predicted).reconstruction
        self.autoencoder.train(bn_mode)
        image_loss = F.mse_loss(decoded, images[:, c:])
        metrics["gradients/dynamics"] = self._step("dynamics", slot_loss + image_loss)
        metrics.update(
            {
                "train/slot_loss": slot_loss.item(),
                "train/image_loss": image_loss.item(),
                "train/dynamics_loss": slot_loss.item() + image_loss.item(),
            }
        )

        # 3. reward model on real slots, every non-first step
        dist = self.reward(slots)
        keep = (~is_first).float()
        reward_loss = -(dist.log_prob(rewards) * keep).sum() / keep.sum().clamp_min(1.0)
        metrics["gradients/reward_predictor"] = self._step("reward", reward_loss)
        mse = (((dist.mean.squeeze(-1) - rewards) ** 2) * keep).sum() / keep.sum().clamp_min(1.0)
        metrics.update({"train/reward_loss": reward_loss.item(), "train/reward_mse_loss": mse.item()})

        # 4. EMA target critic, before imagination
        self.critic_target.update(self.critic)

        # 5. imagination with the world model and the value models frozen (dynamics in eval mode)
        self.dynamics.eval()
        with frozen(self.dynamics, self.reward, self.critic):
            rollout = imagine(self.dynamics, self.actor, slots[:, :c], actions[:, 1:c], h)
            rewards_hat = self.reward(rollout.slots, start=c).mean.squeeze(-1)  # (B, H): frames C..C+H−1
            values_hat = self.critic(rollout.slots, start=c).mean.squeeze(-1)
        self.dynamics.train()
        returns = lambda_returns(rewards_hat, values_hat, learn.gamma, learn.lam)  # (B, H)
        imagined = rollout.slots.detach()
        with torch.no_grad():
            target_values = self.critic_target.model(imagined[:, :-1], start=c - 1).mean.squeeze(-1)
        self.normalizer.update(returns[:, :-1])

        # 6. actor
        loss, actor_metrics = actor_loss(
            returns, target_values, rollout.entropies, self.weights, self.normalizer.scale, learn.entropy
        )
        metrics["gradients/actor"] = self._step("actor", loss)
        metrics.update(actor_metrics)

        # 7. critic on the detached imagined states C−1 .. C+H−2
        values = self.critic(imagined[:, :-1], start=c - 1)
        loss, critic_metrics = critic_loss(
            values, returns.detach(), target_values, self.weights, learn.critic_regularizer
        )
        metrics["gradients/critic"] = self._step("critic", loss)
        metrics.update(critic_metrics)
        self.updates += 1
        return metrics

    # ---------------------------------------------------------------- acting

    @torch.no_grad()
    def observe(self, state: EpisodeState, obs: np.ndarray, is_first: bool) -> EpisodeState:
        """Encode one new frame (uint8 HWC) into the episode's slot history (agent.md §10)."""
        self.eval()
        if is_first:
            state = EpisodeState()
        image = to_float_images(torch.as_tensor(np.ascontiguousarray(obs), device=self.device))[None, None]
        prior = state.history[-1] if state.history else None
        slots, _ = self.autoencoder.encode(image, prior_slots=prior)
        state.history.append(slots[:, -1])
        return state

    @torch.no_grad()
    def act(self, state: EpisodeState, mode: str) -> np.ndarray:
        """The action for the latest frame: 'train' samples, 'eval' takes the mean; in [−1, 1]."""
        self.eval()
        history = torch.stack(state.history, dim=1)  # (1, t, N, D)
        return self.actor.act(history, mode)[0].cpu().numpy().astype(np.float32)

    # ---------------------------------------------------------------- visualisations

    @torch.no_grad()
    def report(self, window: Window) -> dict[str, np.ndarray]:
        """PNG-ready images (agent.md §11.6) for the first sequence of a replay window."""
        from sold_agent.logging.report import attention_rows, image_rows, overlay, slot_attention_weights

        self.eval()
        learn = self.preset.learn
        c, h = learn.context, learn.horizon
        images = to_float_images(torch.as_tensor(window.obs[:1], device=self.device))
        actions = torch.as_tensor(window.action[:1], device=self.device)
        out = self.autoencoder(images)
        d = out.decoded
        n = d.masks.shape[2]
        slot_rows = [(f"slot {k}", d.rgbs[0, :, k] * d.masks[0, :, k]) for k in range(n)]
        result = {
            "autoencoder_reconstruction": image_rows(
                [("input", images[0]), ("recon", d.reconstruction[0]), ("masks", overlay(d.masks[0])), *slot_rows],
                "SAVi decomposition of a replay window",
            )
        }
        predicted = self.dynamics.rollout(out.slots, actions[:, 1:], steps=h, num_context=c)
        p = self.autoencoder.decode(torch.cat([out.slots[:, :c], predicted], dim=1))
        ticks = [f"T={i}" + ("" if i >= c else " ctx") for i in range(c + h)]
        result["dynamics_prediction"] = image_rows(
            [("truth", images[0]), ("predicted", p.reconstruction[0]), ("masks", overlay(p.masks[0]))],
            f"open-loop dynamics: {c} context frames, then {h} predicted",
            [ticks, [], []],
        )
        dist = self.reward(out.slots)
        truth = [f"r={v:.2f}" for v in window.reward[0].tolist()]
        guess = [f"r^={v:.2f}" for v in dist.mean[0, :, 0].tolist()]
        result["reward_prediction"] = image_rows(
            [("truth", images[0]), ("recon", d.reconstruction[0])], "reward: true / predicted", [truth, guess]
        )
        extra = 1 + self.preset.sat.registers
        _, weights = self.reward.sat(out.slots, need_weights=True)
        w = slot_attention_weights(weights, out.slots.shape[1], n, extra)[0]
        result["reward_predictor_attention"] = image_rows(
            attention_rows(d.reconstruction[0], d.rgbs[0], d.masks[0], w), "reward model: attention rollout"
        )
        rollout = imagine(self.dynamics, self.actor, out.slots[:, :c], actions[:, 1:c], h)
        q = self.autoencoder.decode(rollout.slots)
        _, weights = self.actor.sat(rollout.slots, need_weights=True)
        w = slot_attention_weights(weights, rollout.slots.shape[1], n, extra)[0]
        rewards = self.reward(rollout.slots).mean[0, :, 0].tolist()
        result["actor_attention"] = image_rows(
            attention_rows(q.reconstruction[0], q.rgbs[0], q.masks[0], w), "actor (imagined): attention rollout"
        )
        result["latent_imagination"] = image_rows(
            [("imagined", q.reconstruction[0])],
            "imagination: context, then imagined frames",
            [[f"r^={v:.2f}" for v in rewards]],
        )
        return result

    # ---------------------------------------------------------------- state

    def training_state(self) -> dict[str, Any]:
        return {
            "model": self.state_dict(),
            "critic_target": self.critic_target.model.state_dict(),
            "optimizers": {g: o.state_dict() for g, o in self.optimizers.items()},
            "steps": dict(self.steps),
            "updates": self.updates,
            "normalizer": self.normalizer.state_dict(),
        }

    def load_training_state(self, state: dict[str, Any]) -> None:
        self.load_state_dict(state["model"])
        self.critic_target.model.load_state_dict(state["critic_target"])
        for group, optimizer in self.optimizers.items():
            optimizer.load_state_dict(state["optimizers"][group])
        self.steps = dict(state["steps"])
        self.updates = int(state["updates"])
        self.normalizer.load_state_dict(state["normalizer"])
