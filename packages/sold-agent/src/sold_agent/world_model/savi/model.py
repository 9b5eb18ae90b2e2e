"""SAVi: encode a video into slots, decode slots into images (agent.md §2.7)."""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from sold_agent.config import SAViConfig
from sold_agent.world_model.savi.decoder import composite, decode_frames, make_decoder
from sold_agent.world_model.savi.encoder import Encoder
from sold_agent.world_model.savi.initializer import SlotInitializer
from sold_agent.world_model.savi.predictor import Predictor
from sold_agent.world_model.savi.slot_attention import SlotAttention


@dataclass
class Decoded:
    """Decoder outputs for (B, T) frames of N slots."""

    reconstruction: torch.Tensor  # (B, T, 3, H, W) in [0, 1]
    rgbs: torch.Tensor  # (B, T, N, 3, H, W) in [0, 1]
    masks: torch.Tensor  # (B, T, N, 1, H, W), sums to 1 over N


@dataclass
class SAViOutput:
    slots: torch.Tensor  # (B, T, N, D)
    attention: torch.Tensor  # (B, T, N, L) slot attention of the last iteration per frame
    decoded: Decoded
    loss: torch.Tensor  # scalar: MSE(reconstruction, images) over all frames


class SAVi(nn.Module):
    def __init__(self, config: SAViConfig) -> None:
        super().__init__()
        self.config = config
        self.encoder = Encoder(config)
        self.initializer = SlotInitializer(config.num_slots, config.slot_dim)
        self.corrector = SlotAttention(config.feature_dim, config.slot_dim)
        self.predictor = Predictor(config.slot_dim, config.predictor_heads, config.predictor_mlp_dim)
        self.decoder = make_decoder(config)
        self.reset_parameters()
        if config.channels_last:
            self.to(memory_format=torch.channels_last)  # 4-D conv weights; other parameters are unchanged

    def reset_parameters(self) -> None:
        """agent.md §2.6: biases 0, every >= 2-D parameter xavier-uniform, then the GRU's biases 0 and an
        orthogonal recurrent weight. LayerNorm weights keep their defaults."""
        for name, param in self.named_parameters():
            # the GRU's biases are named bias_ih / bias_hh: match the last name component, not its ending
            if name.rsplit(".", 1)[-1].startswith("bias"):
                nn.init.zeros_(param)
            elif param.dim() >= 2:
                nn.init.xavier_uniform_(param)
        nn.init.orthogonal_(self.corrector.gru.weight_hh)

    def encode(
        self,
        images: torch.Tensor,
        actions: torch.Tensor | None = None,
        prior_slots: torch.Tensor | None = None,
        initial_slots: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """images (B, T, 3, H, W) in [0, 1] -> slots (B, T, N, D), attention (B, T, N, L).

        Without ``prior_slots`` (B, N, D) the first frame starts from the learned initial slots (or from
        ``initial_slots`` (B, N, D), e.g. permuted ones) with ``iterations_first`` slot-attention
        iterations; every later frame starts from the predictor's output with ``iterations``. ``actions``
        are accepted for the interface and ignored: SAVi's predictor is not action-conditioned (§2.4).
        """
        del actions
        b, t = images.shape[:2]
        frames = images.flatten(0, 1)
        if self.config.channels_last:
            frames = frames.contiguous(memory_format=torch.channels_last)
        features = self.encoder(frames)  # frames are independent: one batched CNN pass
        keys, values = self.corrector.keys_values(features)
        # unbind, not keys[:, step]: indexing would give each step's backward a zero-filled full-size gradient
        keys = keys.view(b, t, *keys.shape[1:]).unbind(1)
        values = values.view(b, t, *values.shape[1:]).unbind(1)
        first = prior_slots is None
        if first:
            slots = self.initializer(b) if initial_slots is None else initial_slots
        else:
            slots = self.predictor(prior_slots)
        all_slots, all_attention = [], []
        for step in range(t):
            iterations = self.config.iterations_first if first and step == 0 else self.config.iterations
            slots, attention = self.corrector(keys[step], values[step], slots, iterations, self.config.slot_gradient)
            all_slots.append(slots)
            all_attention.append(attention)
            if step < t - 1:
                slots = self.predictor(slots)
        return torch.stack(all_slots, dim=1), torch.stack(all_attention, dim=1)

    def decode(self, slots: torch.Tensor) -> Decoded:
        """slots (B, T, N, D) -> Decoded."""
        b, t = slots.shape[:2]
        decoded = decode_frames(self.decoder, slots.flatten(0, 1), self.config.decode_chunk)
        decoded = decoded.view(b, t, *decoded.shape[1:])
        return Decoded(*composite(decoded))

    def forward(self, images: torch.Tensor, initial_slots: torch.Tensor | None = None) -> SAViOutput:
        """images (B, T, 3, H, W) in [0, 1] -> SAViOutput with the pre-training loss."""
        slots, attention = self.encode(images, initial_slots=initial_slots)
        decoded = self.decode(slots)
        loss = F.mse_loss(decoded.reconstruction, images)
        return SAViOutput(slots, attention, decoded, loss)
