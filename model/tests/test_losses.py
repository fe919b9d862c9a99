import math

import pytest
import torch

from cranepick_model import losses


def test_smooth_l1():
    out = losses.smooth_l1(torch.tensor([0.5, -2.0, 0.0]), beta=1.0)
    assert out.tolist() == pytest.approx([0.125, 1.5, 0.0])
    assert losses.smooth_l1(torch.tensor([-0.3]), beta=0.0).item() == pytest.approx(0.3)


def test_rpn_objectness_loss():
    out = losses.rpn_objectness_loss(torch.tensor([0.0, 2.0]), torch.tensor([1, 0]))
    assert out.item() == pytest.approx((math.log(2) + math.log(1 + math.e ** 2)) / 2, rel=1e-6)


def test_box_regression_loss_divides_by_sampled_count():
    deltas = torch.tensor([[0.0, 0.0, 0.0, 0.0]])
    targets = torch.tensor([[0.5, 0.0, 0.0, -2.0]])
    assert losses.box_regression_loss(deltas, targets, 4, beta=1.0).item() == pytest.approx((0.125 + 1.5) / 4)
    assert losses.box_regression_loss(torch.zeros(0, 4), torch.zeros(0, 4), 4, 1.0).item() == 0.0


def test_orientation_loss_with_invalid_class():
    logits = torch.zeros(2, 19)
    assert losses.orientation_loss(logits, torch.tensor([0, 5])).item() == pytest.approx(math.log(19))
    logits = torch.full((2, 19), -10.0)
    logits[0, 0] = 10.0  # confident "invalid" for a negative: loss log(1 + 18 e^-20)
    logits[1, 3] = 10.0  # confident bin 2 for a positive of bin 4 (label 5): loss 20 + log(1 + 18 e^-20)
    small = math.log(1 + 18 * math.exp(-20))
    out = losses.orientation_loss(logits, torch.tensor([0, 5])).item()
    assert out == pytest.approx((small + 20 + small) / 2, rel=1e-6)


def test_hard_pixel_semantic_loss_keeps_the_hardest_quarter():
    # 2x2 image, 2 classes; per-pixel CE = log(1 + exp(-margin)) with margins 3, 1, 0, -2
    margins = torch.tensor([3.0, 1.0, 0.0, -2.0])
    logits = torch.stack([torch.zeros(4), margins]).reshape(1, 2, 2, 2)
    target = torch.ones(1, 2, 2, dtype=torch.int64)
    ce = [math.log(1 + math.exp(-m)) for m in margins.tolist()]
    assert losses.hard_pixel_semantic_loss(logits, target, 0.25).item() == pytest.approx(max(ce), rel=1e-6)
    assert losses.hard_pixel_semantic_loss(logits, target, 0.5).item() == pytest.approx((ce[2] + ce[3]) / 2, rel=1e-6)
    assert losses.hard_pixel_semantic_loss(logits, target, 1.0).item() == pytest.approx(sum(ce) / 4, rel=1e-6)


def test_normalized_focal_loss():
    logits = torch.tensor([[[0.0, math.log(3.0)], [math.log(3.0), 0.0]]])  # q = 0.5, 0.75, 0.25, 0.5
    target = torch.tensor([[[1.0, 1.0], [0.0, 0.0]]])
    q = [0.5, 0.75, 0.25, 0.5]
    w = [(1 - v) ** 2 for v in q]
    expected = -sum(wi * math.log(qi) for wi, qi in zip(w, q)) / sum(w)
    out = losses.normalized_focal_loss(logits, target, gamma=2.0)
    assert out.item() == pytest.approx(expected, rel=1e-6)
    # gamma = 0 is plain binary cross-entropy averaged over pixels
    bce = torch.nn.functional.binary_cross_entropy_with_logits(logits, target)
    assert losses.normalized_focal_loss(logits, target, gamma=0.0).item() == pytest.approx(bce.item(), rel=1e-6)


def test_normalized_focal_loss_averages_masks():
    a = losses.normalized_focal_loss(torch.zeros(1, 2, 2), torch.ones(1, 2, 2))
    b = losses.normalized_focal_loss(torch.full((1, 2, 2), 2.0), torch.zeros(1, 2, 2))
    both = losses.normalized_focal_loss(torch.stack([torch.zeros(2, 2), torch.full((2, 2), 2.0)]),
                                        torch.stack([torch.ones(2, 2), torch.zeros(2, 2)]))
    assert both.item() == pytest.approx((a.item() + b.item()) / 2, rel=1e-6)
