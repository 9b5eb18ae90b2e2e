"""FG-ARI against hand-computed values and scikit-learn's adjusted_rand_score."""

from __future__ import annotations

import math

import pytest
import torch
from sklearn import metrics as sklearn_metrics

from sold_agent.metrics import adjusted_rand_index, fg_ari, nanmean


def ari(true, pred):
    return float(adjusted_rand_index(torch.tensor([true]), torch.tensor([pred]))[0])


def test_hand_computed_cases():
    # true {0,1},{2,3}; pred {0,1},{2},{3}: sum C(n_ij,2) = 1, sum C(a,2) = 2, sum C(b,2) = 1, C(4,2) = 6:
    # (1 - 2/6) / ((2 + 1)/2 - 2/6) = 4/7
    assert ari([0, 0, 1, 1], [0, 0, 1, 2]) == pytest.approx(4 / 7)
    # crossing partitions: (0 - 4/6) / (2 - 4/6) = -1/2
    assert ari([0, 0, 1, 1], [0, 1, 0, 1]) == pytest.approx(-0.5)
    assert ari([0, 0, 1, 1, 2], [5, 5, 3, 3, 0]) == pytest.approx(1.0)  # a relabelling
    assert ari([1, 1, 1], [0, 0, 0]) == 1.0  # both one cluster (scikit-learn's convention)
    assert ari([1, 1, 1, 1], [0, 0, 1, 1]) == 0.0  # one true segment split in two


def test_matches_scikit_learn_on_random_labelings():
    gen = torch.Generator().manual_seed(0)
    for _ in range(200):
        size = int(torch.randint(1, 60, (1,), generator=gen))
        true = torch.randint(int(torch.randint(1, 6, (1,), generator=gen)), (size,), generator=gen)
        pred = torch.randint(int(torch.randint(1, 8, (1,), generator=gen)), (size,), generator=gen)
        ours = float(adjusted_rand_index(true[None], pred[None])[0])
        assert ours == pytest.approx(sklearn_metrics.adjusted_rand_score(true.numpy(), pred.numpy()), abs=1e-12)


def test_fg_ari_ignores_background_pixels_and_matches_scikit_learn():
    gen = torch.Generator().manual_seed(1)
    segmentation = torch.randint(0, 6, (4, 8, 8), generator=gen)
    masks = torch.rand(4, 5, 1, 8, 8, generator=gen).softmax(dim=1)
    scores = fg_ari(segmentation, masks, background=(0, 1, 2))
    pred = masks.squeeze(2).argmax(dim=1)
    for i in range(4):
        keep = segmentation[i] > 2
        expected = sklearn_metrics.adjusted_rand_score(segmentation[i][keep].numpy(), pred[i][keep].numpy())
        assert float(scores[i]) == pytest.approx(expected, abs=1e-12)


def test_a_perfect_foreground_split_scores_one_whatever_the_background_does():
    segmentation = torch.zeros(1, 4, 4, dtype=torch.long)
    segmentation[0, 0, :2] = 3
    segmentation[0, 3, 2:] = 4
    masks = torch.zeros(1, 3, 4, 4)
    masks[0, 0] = 1.0  # the background all in slot 0 ...
    masks[0, 0, 0, :2], masks[0, 1, 0, :2] = 0.0, 1.0  # ... object 3 in slot 1
    masks[0, 0, 3, 2:], masks[0, 2, 3, 2:] = 0.0, 1.0  # ... object 4 in slot 2
    assert float(fg_ari(segmentation, masks, background=(0,))[0]) == 1.0
    merged = masks.clone()
    merged[0, 1, 3, 2:], merged[0, 2, 3, 2:] = 1.0, 0.0  # both objects in slot 1
    assert float(fg_ari(segmentation, merged, background=(0,))[0]) == 0.0


def test_images_without_foreground_are_nan_and_left_out_of_the_mean():
    segmentation = torch.zeros(2, 4, 4, dtype=torch.long)
    segmentation[1, :2] = 3
    segmentation[1, 2:] = 4
    masks = torch.zeros(2, 2, 4, 4)
    masks[:, 0, :2], masks[:, 1, 2:] = 1.0, 1.0
    scores = fg_ari(segmentation, masks, background=(0,))
    assert math.isnan(float(scores[0])) and float(scores[1]) == 1.0
    assert nanmean(scores) == 1.0


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="same shape"):
        adjusted_rand_index(torch.zeros(1, 3, dtype=torch.long), torch.zeros(1, 4, dtype=torch.long))
    with pytest.raises(ValueError, match="non-negative"):
        adjusted_rand_index(torch.tensor([[0, -1]]), torch.tensor([[0, 0]]))
    with pytest.raises(ValueError, match="do not match"):
        fg_ari(torch.zeros(1, 4, 4, dtype=torch.long), torch.rand(1, 2, 5, 5), background=(0,))
