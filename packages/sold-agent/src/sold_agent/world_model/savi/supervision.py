"""S5 (ours, privileged; issue 18 item 4): SAVi's masks supervised by the ground-truth segmentation.

Not in the paper, whose SAVi learns from reconstruction alone, and off in every preset. It answers one
question: are slots that locate the robot and the target well enough for the agent to learn from pixels?

The segments are grouped into entities (``entity_classes``): 0 the static scene (background, table and the
goal marker of Push and Pick), 1 the robot, 2 + i object i. SAVi decides which slot takes which entity: for
each sequence, the entities are matched one-to-one to the slots that already cover them best (Hungarian
matching on the cost below, one matching for all frames of the sequence, so a slot must keep its entity over
time), and only then is each entity's mask pulled towards its segment. No slot index is tied to an entity, so
the slots learn nothing about which object is the target that unsupervised SAVi would not (a fixed slot per
object would hand the target's identity to the agent on the relational tasks).

The loss of a sequence is, per entity present, the mean over its pixels of -log(mask of its matched slot),
averaged over the entities (each counts equally: a 30-pixel sphere weighs as much as the table); the batch
loss is the mean over sequences.
"""

from __future__ import annotations

import numpy as np
import torch
from scipy.optimize import linear_sum_assignment

from sold_agent import envs

EPS = 1e-6  # added inside the log: a pixel held by the wrong slot still gets a gradient (a clamp would give 0)
NUM_ENTITIES = 2 + 5  # scene, robot, objects 0..4 (sold_envs.core.scene.MAX_OBJECTS)


def entity_classes(segmentation: torch.Tensor) -> torch.Tensor:
    """segmentation (...) ground-truth ids -> (...) long entity classes: 0 scene, 1 robot, 2 + i object i."""
    robot, first_object, goal = envs.entity_ids()
    seg = segmentation.long()
    classes = torch.zeros_like(seg)  # background, table, goal marker
    classes = torch.where(seg == robot, torch.ones_like(seg), classes)
    return torch.where((seg >= first_object) & (seg < goal), seg - first_object + 2, classes)


def check_slots(segmentation: torch.Tensor, num_slots: int) -> None:
    """Refuse a SAVi with fewer slots than the entities some sequence shows. segmentation (E, T, H, W)."""
    classes = entity_classes(segmentation).flatten(1)  # (E, T·H·W)
    present = torch.zeros(classes.shape[0], NUM_ENTITIES, dtype=torch.bool)
    present.scatter_(1, classes, True)
    most = int(present.sum(dim=1).max()) if len(present) else 0
    if most > num_slots:
        raise ValueError(
            f"mask supervision needs a slot per entity: a sequence shows {most} (scene, robot and objects), "
            f"but SAVi has {num_slots} slots"
        )


def entity_costs(masks: torch.Tensor, classes: torch.Tensor) -> torch.Tensor:
    """masks (T, N, H, W) of one sequence, classes (T, H, W) -> (E, N): the mean over entity e's pixels of
    -log(mask_k + EPS), for each slot k (rows of absent entities are 0)."""
    nll = -(masks + EPS).log().permute(1, 0, 2, 3).flatten(1)  # (N, P)
    onehot = torch.nn.functional.one_hot(classes.flatten(), NUM_ENTITIES).to(nll.dtype)  # (P, E)
    counts = onehot.sum(dim=0)  # (E,)
    return (nll @ onehot).T / counts.clamp_min(1.0)[:, None]


def mask_cross_entropy(masks: torch.Tensor, segmentation: torch.Tensor) -> torch.Tensor:
    """masks (B, T, N, 1, H, W) summing to 1 over N, segmentation (B, T, H, W) -> scalar: per sequence, the
    entities matched to slots (Hungarian, on the detached costs), the mean of their matched costs; then the
    mean over sequences."""
    masks = masks.squeeze(3)
    classes = entity_classes(segmentation.to(masks.device))
    losses = []
    for b in range(masks.shape[0]):
        costs = entity_costs(masks[b], classes[b])  # (E, N)
        present = torch.bincount(classes[b].flatten(), minlength=NUM_ENTITIES) > 0
        rows = torch.nonzero(present).flatten()
        if len(rows) > masks.shape[2]:
            raise ValueError(
                f"mask supervision needs a slot per entity: a sequence shows {len(rows)}, SAVi has {masks.shape[2]}"
            )
        chosen = costs[rows]
        entity, slot = linear_sum_assignment(chosen.detach().cpu().numpy())
        losses.append(chosen[torch.as_tensor(entity), torch.as_tensor(slot)].mean())
    return torch.stack(losses).mean()


def matched_slots(masks: torch.Tensor, segmentation: torch.Tensor) -> np.ndarray:
    """masks (T, N, 1, H, W), segmentation (T, H, W) of one sequence -> (NUM_ENTITIES,) the slot matched to
    each entity, -1 for entities the sequence does not show (for pictures and tests)."""
    classes = entity_classes(segmentation)
    costs = entity_costs(masks.squeeze(2), classes)
    present = torch.nonzero(torch.bincount(classes.flatten(), minlength=NUM_ENTITIES) > 0).flatten()
    entity, slot = linear_sum_assignment(costs[present].detach().cpu().numpy())
    out = np.full(NUM_ENTITIES, -1)
    out[present.numpy()[entity]] = slot
    return out
