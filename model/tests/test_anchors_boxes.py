import math

import pytest
import torch

from cranepick_model.anchors import AnchorGenerator, cell_anchors, grid_anchors
from cranepick_model.box_coder import DELTA_CLAMP, BoxCoder, clip_boxes, remove_small
from cranepick_model.matching import BELOW_LOW, BETWEEN, BalancedSampler, Matcher, box_iou


def test_cell_anchors_by_hand():
    a = cell_anchors([16], [0.25, 1.0])
    # ratio 0.25: w = 16 / 0.5 = 32, h = 16 * 0.5 = 8
    assert a.tolist() == [[-16, -4, 16, 4], [-8, -8, 8, 8]]


def test_grid_order_is_row_column_anchor():
    g = grid_anchors([8], [1.0, 4.0], stride=4, height=2, width=3)
    assert g.shape == (2 * 3 * 2, 4)
    base = cell_anchors([8], [1.0, 4.0])
    # element (row 1, column 2, anchor 1)
    idx = (1 * 3 + 2) * 2 + 1
    assert g[idx].tolist() == (base[1] + torch.tensor([8.0, 4.0, 8.0, 4.0])).tolist()


def test_generator_caches_per_shape():
    gen = AnchorGenerator(levels=[2, 3], sizes=[[8], [16]], aspect_ratios=[1.0])
    a = gen([(4, 4), (2, 2)])
    assert [t.shape[0] for t in a] == [16, 4]
    assert gen([(4, 4), (2, 2)])[0] is a[0]
    assert gen.num_anchors_per_cell == 1


def test_box_coder_by_hand_and_round_trip():
    coder = BoxCoder((10.0, 10.0, 5.0, 5.0))
    ref = torch.tensor([[0.0, 0.0, 10.0, 20.0]])
    box = torch.tensor([[1.0, 2.0, 21.0, 22.0]])
    d = coder.encode(box, ref)
    # centres (5, 10) -> (11, 12), sizes (10, 20) -> (20, 20)
    assert d[0].tolist() == pytest.approx([10 * 6 / 10, 10 * 2 / 20, 5 * math.log(2), 0.0], rel=1e-6)
    assert coder.decode(d, ref)[0].tolist() == pytest.approx(box[0].tolist(), abs=1e-5)
    huge = coder.decode(torch.tensor([[0.0, 0.0, 1000.0, 0.0]]), ref)
    assert (huge[0, 2] - huge[0, 0]).item() == pytest.approx(10 * math.exp(DELTA_CLAMP), rel=1e-5)


def test_clip_and_remove_small():
    boxes = torch.tensor([[-5.0, -5.0, 5.0, 5.0], [8.0, 8.0, 30.0, 30.0], [1.0, 1.0, 1.5, 9.0]])
    clipped = clip_boxes(boxes, height=10, width=20)
    assert clipped.tolist() == [[0, 0, 5, 5], [8, 8, 20, 10], [1, 1, 1.5, 9]]
    assert remove_small(clipped, 1.0).tolist() == [0, 1]


def test_box_iou_by_hand():
    a = torch.tensor([[0.0, 0.0, 2.0, 2.0]])
    b = torch.tensor([[1.0, 0.0, 3.0, 2.0], [5.0, 5.0, 6.0, 6.0], [0.0, 0.0, 2.0, 2.0]])
    assert box_iou(a, b)[0].tolist() == pytest.approx([1 / 3, 0.0, 1.0])


def test_matcher_thresholds_and_low_quality():
    iou = torch.tensor([[0.9, 0.5, 0.1, 0.0],
                        [0.0, 0.0, 0.2, 0.35]])
    m = Matcher(0.7, 0.3, allow_low_quality=False)(iou)
    assert m.tolist() == [0, BETWEEN, BELOW_LOW, BETWEEN]
    m = Matcher(0.7, 0.3, allow_low_quality=True)(iou)
    assert m.tolist() == [0, BETWEEN, BELOW_LOW, 1]  # gt 1's best prediction (0.35) is kept for it
    assert Matcher(0.5, 0.5, False)(torch.zeros(0, 3)).tolist() == [BELOW_LOW] * 3
    with pytest.raises(ValueError):
        Matcher(0.3, 0.7, False)


def test_balanced_sampler():
    labels = torch.tensor([1] * 10 + [0] * 100 + [-1] * 5)
    pos, neg = BalancedSampler(32, 0.25)(labels, torch.Generator().manual_seed(0))
    assert len(pos) == 8 and len(neg) == 24
    assert (labels[pos] == 1).all() and (labels[neg] == 0).all()
    pos, neg = BalancedSampler(32, 0.5)(torch.tensor([1, 1, 0, 0, 0]))
    assert len(pos) == 2 and len(neg) == 3
