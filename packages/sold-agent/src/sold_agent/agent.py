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

from sold_agent import envs
from sold_agent.behavior.actor import Actor, replay_policy
from sold_agent.behavior.critic import EMATarget, TwoHotModel
from sold_agent.behavior.imagination import frozen, imagine
from sold_agent.behavior.imitation import oracle_bc_loss
from sold_agent.behavior.losses import actor_loss, critic_loss
from sold_agent.behavior.replay_advantage import replay_actor_loss, replay_advantages, replay_log_probs
from sold_agent.behavior.returns import discount_weights, lambda_returns
from sold_agent.config import DynamicsConfig, Preset, SATConfig
from sold_agent.data.offline import to_float_images
from sold_agent.data.replay import Window
from sold_agent.nn.normalize import ReturnNormalizer
from sold_agent.world_model.cnn_autoencoder import CNNAutoencoder
from sold_agent.world_model.dynamics import OCVPSeq
from sold_agent.world_model.savi.model import SAVi
from sold_agent.world_model.state_slots import FEATURES as STATE_FEATURES
from sold_agent.world_model.state_slots import StateSlots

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
    """What acting carries through an episode: the slot history, one (1, N, D) entry per frame, and (state
    slots) the entity positions of the last frame, for velocities."""

    history: list[torch.Tensor] = field(default_factory=list)
    positions: np.ndarray | None = None


class NoAutoencoder(nn.Module):
    """The state agent's stand-in (R5): slots come from the env's info, there is nothing to encode or train."""

    def forward(self, images: torch.Tensor) -> None:
        raise RuntimeError("state slots are built from the env's info, not from images")


def imagination_starts(
    slots: torch.Tensor, actions: torch.Tensor, context: int, mode: str, count: int = 0
) -> tuple[torch.Tensor, torch.Tensor]:
    """Contexts to imagine from (R3). slots (B, T, N, D); actions (B, T, A) with actions[:, j] leading to
    frame j. 'context': the first C frames of each window -> (B, C, N, D), (B, C − 1, A). 'all': every window
    of C consecutive frames, start-major -> (B·(T − C + 1), C, N, D), (B·(T − C + 1), C − 1, A); with
    ``count`` > 0 a random subset of that many of them (torch's global generator, so seeded runs repeat)."""
    if mode == "context":
        return slots[:, :context], actions[:, 1:context]
    if mode != "all":
        raise ValueError(f"imagine_from must be 'context' or 'all', got {mode!r}")
    b, t = slots.shape[:2]
    order = torch.arange(b * (t - context + 1), device=slots.device)  # start-major: start i // B, row i % B
    if 0 < count < order.numel():
        order = order[torch.randperm(order.numel())[:count].to(slots.device)]
    rows, frames = order % b, (order // b)[:, None] + torch.arange(context, device=slots.device)
    return slots[rows[:, None], frames], actions[rows[:, None], frames[:, 1:]]


class SOLDAgent(nn.Module):
    def __init__(self, preset: Preset, action_dim: int, device: torch.device | str = "cpu") -> None:
        super().__init__()
        self.preset, self.action_dim = preset, action_dim
        learn = preset.learn
        if learn.autoencoder == "cnn":
            self.autoencoder: nn.Module = CNNAutoencoder(preset.savi.image_size)
            slot_dim = CNNAutoencoder.slot_dim
        elif learn.autoencoder == "state":
            self.autoencoder = NoAutoencoder()
            slot_dim = STATE_FEATURES
        else:
            self.autoencoder = SAVi(preset.savi)
            slot_dim = preset.savi.slot_dim
        dyn, sat = model_sizes(preset)
        self.dynamics = OCVPSeq(
            slot_dim,
            action_dim,
            dyn.dim,
            dyn.heads,
            dyn.layers,
            dyn.ffn,
            dyn.max_length,
            dyn.dropout,
            zero_init_output=dyn.zero_init_output,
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
        # state slots have no autoencoder parameters, hence no autoencoder optimiser
        self.groups = tuple(g for g in GROUPS if any(True for _ in getattr(self, g).parameters()))
        self.optimizers = {g: torch.optim.Adam(getattr(self, g).parameters(), lr=rates[g]) for g in self.groups}
        self.steps = dict.fromkeys(self.groups, 0)  # gradient steps per optimiser (warm-up counters)
        self.state_slots: StateSlots | None = None  # set by attach_env for the state agent
        self.updates = 0
        self.register_buffer("weights", discount_weights(learn.horizon, learn.gamma).to(device), persistent=False)

    # ---------------------------------------------------------------- one update

    @property
    def uses_slot_cache(self) -> bool:
        """Whether updates read the slots stored while acting (slot cache R2, state slots R5)."""
        learn = self.preset.learn
        return learn.cached_slots or learn.autoencoder == "state"

    def _step(self, group: str, loss: torch.Tensor, metrics: dict[str, float], name: str) -> None:
        """Backward, clip, warm-up LR, Adam step for one parameter group; logs the gradient norm before
        (``gradients/<name>_pre_clip``) and after clipping (``gradients/<name>``)."""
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
        metrics[f"gradients/{name}_pre_clip"] = norm
        metrics[f"gradients/{name}"] = min(norm, self.clips[group])

    def _slots(self, window: Window, images: torch.Tensor | None, metrics: dict[str, float]) -> torch.Tensor:
        """Step 1 of agent.md §7: the window's slots (B, T, N, D), detached; the autoencoder is fine-tuned
        here when the preset says so, and no other loss reaches it."""
        learn = self.preset.learn
        if self.uses_slot_cache:
            if window.slots is None:
                raise ValueError("this agent reads slots from the replay buffer, but the window has none")
            return torch.as_tensor(window.slots, device=self.device)
        if learn.finetune_autoencoder:
            out = self.autoencoder(images)
            self._step("autoencoder", out.loss, metrics, "autoencoder")
        else:
            with torch.no_grad():
                out = self.autoencoder(images)
        metrics["train/reconstruction_loss"] = out.loss.item()
        return out.slots.detach()

    def _train_dynamics(
        self, slots: torch.Tensor, actions: torch.Tensor, images: torch.Tensor | None, metrics: dict[str, float]
    ) -> None:
        """Step 2: open-loop prediction of the horizon from the context; slot loss, plus (with images) the
        image loss through the decoder without decoder weight gradients (A9). Logs the error per step."""
        c, h = self.preset.learn.context, self.preset.learn.horizon
        predicted = self.dynamics.rollout(slots, actions[:, 1:], steps=h, num_context=c)
        error = (predicted - slots[:, c:]) ** 2  # (B, H, N, D)
        slot_loss = error.mean()
        loss = slot_loss
        if images is not None:
            bn_mode = self.autoencoder.training
            self.autoencoder.eval()  # BatchNorm statistics (CNN autoencoder) are not updated by predictions
            with frozen(self.autoencoder):
                decoded = self.autoencoder.decode(predicted).reconstruction
            self.autoencoder.train(bn_mode)
            image_loss = F.mse_loss(decoded, images[:, c:])
            loss = slot_loss + image_loss
            metrics["train/image_loss"] = image_loss.item()
        self._step("dynamics", loss, metrics, "dynamics")
        metrics.update({"train/slot_loss": slot_loss.item(), "train/dynamics_loss": loss.item()})
        for k, value in enumerate(error.detach().mean(dim=(0, 2, 3)).tolist()):
            metrics[f"dynamics/open_loop_mse_{k + 1:02d}"] = value

    def _train_reward(
        self, slots: torch.Tensor, rewards: torch.Tensor, is_first: torch.Tensor, metrics: dict[str, float]
    ) -> None:
        """Step 3: the reward model on real slots, every non-first step."""
        dist = self.reward(slots)
        keep = (~is_first).float()
        reward_loss = -(dist.log_prob(rewards) * keep).sum() / keep.sum().clamp_min(1.0)
        self._step("reward", reward_loss, metrics, "reward_predictor")
        mse = (((dist.mean.squeeze(-1) - rewards) ** 2) * keep).sum() / keep.sum().clamp_min(1.0)
        metrics.update({"train/reward_loss": reward_loss.item(), "train/reward_mse_loss": mse.item()})

    def _train_behavior(
        self,
        slots: torch.Tensor,
        actions: torch.Tensor,
        metrics: dict[str, float],
        rewards: torch.Tensor | None = None,
        oracle: torch.Tensor | None = None,
        advice: torch.Tensor | None = None,
    ) -> None:
        """Steps 5-7: imagination from the chosen starts (R3) with the world model and value models frozen,
        λ-returns, the actor loss, then the critic on the detached imagined states C−1 .. C+H−2. With R15 the
        actor loss adds the replay term on the window's own slots, actions and ``rewards`` (B, T); with R17
        the imitation term on the steps whose ``oracle`` flag (B, T) is set, or with R23 on every step,
        towards the oracle's ``advice`` (B, T, A)."""
        learn = self.preset.learn
        c, h = learn.context, learn.horizon
        context, context_actions = imagination_starts(slots, actions, c, learn.imagine_from, learn.imagine_starts)
        self.dynamics.eval()
        with frozen(self.dynamics, self.reward, self.critic):
            reinforce = learn.actor_gradient == "reinforce"  # R14
            rollout = imagine(
                self.dynamics,
                self.actor,
                context,
                context_actions,
                h,
                learn.actor_window,
                learn.clamp_actions,
                pathwise=not reinforce,
            )
            rewards_hat = self.reward(rollout.slots, start=c).mean.squeeze(-1)  # (B', H): frames C..C+H−1
            values_hat = self.critic(rollout.slots, start=c).mean.squeeze(-1)
        self.dynamics.train()
        returns = lambda_returns(rewards_hat, values_hat, learn.gamma, learn.lam)  # (B', H)
        imagined = rollout.slots.detach()
        with torch.no_grad():
            target_values = self.critic_target.model(imagined[:, :-1], start=c - 1).mean.squeeze(-1)
        self.normalizer.update(returns[:, :-1])

        loss, actor_metrics = actor_loss(
            returns,
            target_values,
            rollout.entropies,
            self.weights,
            self.normalizer.scale,
            learn.entropy,
            rollout.log_probs if reinforce else None,
        )
        if learn.replay_actor_weight > 0:  # R15
            if rewards is None:
                raise ValueError("replay_actor_weight > 0 (R15) needs the window's rewards")
            with torch.no_grad():
                values = self.critic_target.model(slots, start=c - 1).mean.squeeze(-1)  # (B, T − C + 1)
                advantages = replay_advantages(rewards[:, c:], values, learn.gamma, learn.lam)
            log_probs = replay_log_probs(self.actor, slots, actions, c, learn.actor_window)
            replay_loss, replay_metrics = replay_actor_loss(log_probs, advantages)
            loss = loss + learn.replay_actor_weight * replay_loss
            actor_metrics.update(replay_metrics)
        if learn.oracle_bc_weight > 0:  # R17: at frames 0 .. T − 2, the action leading to frame t + 1
            if oracle is None:
                raise ValueError("oracle_bc_weight > 0 (R17) needs the window's oracle flags")
            bc_loss, bc_metrics = self._imitation_loss(slots, actions, oracle, advice)
            loss = loss + learn.oracle_bc_weight * bc_loss
            actor_metrics.update(bc_metrics)
        self._step("actor", loss, metrics, "actor")
        metrics.update(actor_metrics)

        values = self.critic(imagined[:, :-1], start=c - 1)
        loss, critic_metrics = critic_loss(
            values, returns.detach(), target_values, self.weights, learn.critic_regularizer
        )
        self._step("critic", loss, metrics, "critic")
        metrics.update(critic_metrics)
        taken = rollout.samples.detach()  # before R10's clip: shows how far the actor reaches outside the box
        metrics.update(
            {
                "imagine/reward": rewards_hat.detach().mean().item(),
                "imagine/return": (self.weights * rewards_hat.detach()).sum(-1).mean().item(),
                "imagine/lambda_return": returns.detach().mean().item(),
                "imagine/value": target_values.mean().item(),
                "imagine/return_scale": self.normalizer.scale,
                "imagine/starts": float(context.shape[0]),
                "actor/entropy": rollout.entropies.detach().mean().item(),
                "actor/action_mean": taken.mean().item(),
                "actor/action_std": taken.std().item(),
                "actor/action_abs_max": taken.abs().max().item(),
            }
        )

    def _imitation_loss(
        self, slots: torch.Tensor, actions: torch.Tensor, oracle: torch.Tensor, advice: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, dict[str, float]]:
        """R17's loss on a replay window: slots (B, T, N, D), actions (B, T, A), oracle flags (B, T); the
        actor's mean at frames 0 .. T − 2 against the recorded action leading to frame t + 1. R23: with the
        oracle's ``advice`` (B, T, A) every step counts, against the oracle's answer at frame t instead."""
        means = replay_policy(self.actor, slots, 0, self.preset.learn.actor_window).mean  # (B, T − 1, A)
        targets, mask = actions[:, 1:], oracle[:, 1:]
        if advice is not None:  # entries 1 .. T − 1 are never a reset: a window lies inside one episode
            targets, mask = advice[:, 1:], torch.ones_like(mask)
        return oracle_bc_loss(means, targets, mask, self.preset.learn.oracle_bc_moving_weight)

    def pretrain_actor(self, window: Window, optimizer: torch.optim.Optimizer) -> float:
        """R18: one behaviour-cloning update of the actor alone on a replay window with oracle flags (B, T):
        R17's loss, the actor's clip, the caller's optimizer. -> the loss (0 for a window without oracle steps,
        which then changes nothing)."""
        if window.oracle is None or window.slots is None:
            raise ValueError("actor pre-training (R18) needs windows with slots and oracle flags")
        self.actor.train()
        slots, actions, oracle = (
            torch.as_tensor(array, device=self.device) for array in (window.slots, window.action, window.oracle)
        )
        advice = None if window.advice is None else torch.as_tensor(window.advice, device=self.device)  # R23
        loss, _ = self._imitation_loss(slots, actions, oracle, advice)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(self.actor.parameters(), self.clips["actor"])
        optimizer.step()
        return loss.item()

    def train_step(self, window: Window) -> dict[str, float]:
        """One SOLD update on a replay window (obs (B, T, H, W, 3) uint8 etc., T = context + horizon): the
        steps of agent.md §7 in order. With the slot cache (R2) or state slots (R5) the window's stored
        slots (B, T, N, D) replace the autoencoder pass and the dynamics loss is the slot loss alone."""
        learn = self.preset.learn
        c, h = learn.context, learn.horizon
        actions = torch.as_tensor(window.action, device=self.device)
        rewards = torch.as_tensor(window.reward, device=self.device)
        is_first = torch.as_tensor(window.is_first, device=self.device)
        if actions.shape[1] != c + h:
            raise ValueError(f"windows of {c + h} steps expected, got {actions.shape[1]}")
        images = None
        if not self.uses_slot_cache:
            images = to_float_images(torch.as_tensor(window.obs, device=self.device))  # (B, T, 3, H, W)
        metrics: dict[str, float] = {}
        self.train()
        slots = self._slots(window, images, metrics)
        self._train_dynamics(slots, actions, images, metrics)
        self._train_reward(slots, rewards, is_first, metrics)
        self.critic_target.update(self.critic)  # 4. EMA target critic, before imagination
        if self.updates >= learn.behavior_after:  # R4: behaviour learning once the world model is sane
            oracle = None if window.oracle is None else torch.as_tensor(window.oracle, device=self.device)
            advice = None if window.advice is None else torch.as_tensor(window.advice, device=self.device)
            self._train_behavior(slots, actions, metrics, rewards, oracle, advice)
        self.updates += 1
        return metrics

    # ---------------------------------------------------------------- acting

    def attach_env(self, env: Any) -> None:
        """The state agent (R5) reads the env's scene layout; any other agent needs nothing of the env."""
        if self.preset.learn.autoencoder == "state":
            self.state_slots = StateSlots(*envs.scene_layout(env))

    @torch.no_grad()
    def observe(
        self, state: EpisodeState, obs: np.ndarray, is_first: bool, info: dict[str, Any] | None = None
    ) -> EpisodeState:
        """Encode one new frame (uint8 HWC; for state slots the step's info) into the episode's slot history
        (agent.md §10)."""
        self.eval()
        if is_first:
            state = EpisodeState()
        if self.preset.learn.autoencoder == "state":
            if self.state_slots is None or info is None:
                raise ValueError("state slots need attach_env(env) first and each step's info")
            slots, state.positions = self.state_slots(envs.scene_entities(info), state.positions)
            state.history.append(torch.as_tensor(slots, device=self.device)[None])
            return state
        image = to_float_images(torch.as_tensor(np.ascontiguousarray(obs), device=self.device))[None, None]
        prior = state.history[-1] if state.history else None
        slots, _ = self.autoencoder.encode(image, prior_slots=prior)
        state.history.append(slots[:, -1])
        return state

    @torch.no_grad()
    def act(self, state: EpisodeState, mode: str) -> np.ndarray:
        """The action for the latest frame: 'train' samples, 'eval' takes the mean; in [−1, 1]."""
        self.eval()
        window = self.preset.learn.actor_window
        history = torch.stack(state.history[-window:] if window > 0 else state.history, dim=1)  # (1, t, N, D)
        return self.actor.act(history, mode)[0].cpu().numpy().astype(np.float32)

    # ---------------------------------------------------------------- visualisations

    @torch.no_grad()
    def report_slots(self, window: Window, images: torch.Tensor) -> tuple[torch.Tensor, Any, str]:
        """The slots the report draws for the first sequence (1, T, N, D), their decoding, and which they are:
        with the slot cache (R2) the cached slots, which the models trained on (computed while acting, from
        the episode start); otherwise the window re-encoded from its first frame, as an update encodes it."""
        if self.uses_slot_cache and window.slots is not None:
            slots = torch.as_tensor(window.slots[:1], device=self.device)
            return slots, self.autoencoder.decode(slots), "cached slots (computed while acting, as the models see them)"
        out = self.autoencoder(images)
        return out.slots, out.decoded, "slots encoded from the window's first frame"

    @torch.no_grad()
    def report(self, window: Window) -> dict[str, np.ndarray]:
        """PNG-ready images (agent.md §11.6) for the first sequence of a replay window; none for state slots,
        which have no decoder to draw with."""
        from sold_agent.logging.report import attention_rows, image_rows, overlay, slot_attention_weights

        if self.preset.learn.autoencoder == "state":
            return {}
        self.eval()
        learn = self.preset.learn
        c, h = learn.context, learn.horizon
        images = to_float_images(torch.as_tensor(window.obs[:1], device=self.device))
        actions = torch.as_tensor(window.action[:1], device=self.device)
        slots, d, which = self.report_slots(window, images)
        n = d.masks.shape[2]
        slot_rows = [(f"slot {k}", d.rgbs[0, :, k] * d.masks[0, :, k]) for k in range(n)]
        result = {
            "autoencoder_reconstruction": image_rows(
                [("input", images[0]), ("recon", d.reconstruction[0]), ("masks", overlay(d.masks[0])), *slot_rows],
                f"SAVi decomposition of a replay window: {which}",
            )
        }
        predicted = self.dynamics.rollout(slots, actions[:, 1:], steps=h, num_context=c)
        p = self.autoencoder.decode(torch.cat([slots[:, :c], predicted], dim=1))
        ticks = [f"T={i}" + ("" if i >= c else " ctx") for i in range(c + h)]
        result["dynamics_prediction"] = image_rows(
            [("truth", images[0]), ("predicted", p.reconstruction[0]), ("masks", overlay(p.masks[0]))],
            f"open-loop dynamics: {c} context frames, then {h} predicted",
            [ticks, [], []],
        )
        dist = self.reward(slots)
        truth = [f"r={v:.2f}" for v in window.reward[0].tolist()]
        guess = [f"r^={v:.2f}" for v in dist.mean[0, :, 0].tolist()]
        result["reward_prediction"] = image_rows(
            [("truth", images[0]), ("recon", d.reconstruction[0])], "reward: true / predicted", [truth, guess]
        )
        extra = 1 + self.preset.sat.registers
        _, weights = self.reward.sat(slots, need_weights=True)
        w = slot_attention_weights(weights, slots.shape[1], n, extra)[0]
        result["reward_predictor_attention"] = image_rows(
            attention_rows(d.reconstruction[0], d.rgbs[0], d.masks[0], w), "reward model: attention rollout"
        )
        rollout = imagine(
            self.dynamics, self.actor, slots[:, :c], actions[:, 1:c], h, learn.actor_window, learn.clamp_actions
        )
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
