"""The refiner (:mod:`refine`) as ONNX graphs OpenCV DNN runs, parity-checked.

Two graphs, the split the C++ runtime will run (docs/model.md, "Mask refinement"):

* ``refine_features.onnx``: ``image`` (1, 3, H, W) normalised as the trunk's input, ``depth``
  (1, 2, H, W) from :func:`refine.depth_channels` of the input-resolution depth, ``seg_features``
  (1, Cs, H/4, W/4) the trunk's -> ``fine`` (1, Cf, H/2, W/2), ``context`` (1, Cc, H/4, W/4); once a frame;
* ``refine_points.onnx``: ``point_features`` (1, K, N, 1), N any -> ``logit_delta`` (1, 1, N, 1); once a
  mask, over its band's points, whose K = :func:`refine.point_channels` features the runtime gathers
  itself (bilinear samples of ``fine`` and ``context``, the raw pixel features) in
  :func:`refine.point_features`' order.

Not yet part of a shipped weights folder: the C++ manifest parser refuses graphs it does not run.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from . import refine
from .export import _export


class _Features(nn.Module):
    def __init__(self, refiner: refine.Refiner):
        super().__init__()
        self.features = refiner.features

    def forward(self, image, depth, seg_features):
        return self.features(image, depth, seg_features)


class _Points(nn.Module):
    def __init__(self, refiner: refine.Refiner):
        super().__init__()
        self.head = refiner.head

    def forward(self, point_features):
        return self.head(point_features)


def export_refiner(refiner: refine.Refiner, input_hw=(288, 384)) -> dict[str, bytes]:
    refiner = refiner.eval()
    h, w = input_hw
    cfg = refiner.cfg
    g = torch.Generator().manual_seed(0)
    image = torch.randn(1, 3, h, w, generator=g)
    depth = torch.rand(1, 2, h, w, generator=g)
    seg = torch.randn(1, cfg["seg_channels"], h // 4, w // 4, generator=g)
    points = torch.randn(1, refine.point_channels(cfg), 64, 1, generator=g)
    features = _export(_Features(refiner), (image, depth, seg), ["image", "depth", "seg_features"],
                       ["fine", "context"])
    heads = _export(_Points(refiner), (points,), ["point_features"], ["logit_delta"],
                    {"point_features": {2: "n"}, "logit_delta": {2: "n"}})
    return {"refine_features.onnx": features, "refine_points.onnx": heads}


def parity(refiner: refine.Refiner, graphs: dict[str, bytes], input_hw=(288, 384),
           point_counts=(1, 37, 2500)) -> dict[str, float]:
    """Max |OpenCV DNN - PyTorch| per output on random inputs (several point counts for the MLP)."""
    import cv2

    refiner = refiner.eval()
    h, w = input_hw
    cfg = refiner.cfg
    g = torch.Generator().manual_seed(1)
    out: dict[str, float] = {}
    net = cv2.dnn.readNetFromONNX(np.frombuffer(graphs["refine_features.onnx"], np.uint8))
    image = torch.randn(1, 3, h, w, generator=g)
    depth = torch.rand(1, 2, h, w, generator=g)
    seg = torch.randn(1, cfg["seg_channels"], h // 4, w // 4, generator=g)
    with torch.no_grad():
        fine, context = refiner.features(image, depth, seg)
    for name, x in (("image", image), ("depth", depth), ("seg_features", seg)):
        net.setInput(x.numpy(), name)
    got = net.forward(["fine", "context"])
    out["fine"] = float(np.abs(got[0] - fine.numpy()).max())
    out["context"] = float(np.abs(got[1] - context.numpy()).max())
    net = cv2.dnn.readNetFromONNX(np.frombuffer(graphs["refine_points.onnx"], np.uint8))
    out["logit_delta"] = 0.0
    for n in point_counts:
        x = torch.randn(1, refine.point_channels(cfg), n, 1, generator=g)
        with torch.no_grad():
            want = refiner.head(x).numpy()
        net.setInput(x.numpy(), "point_features")
        out["logit_delta"] = max(out["logit_delta"], float(np.abs(net.forward("logit_delta") - want).max()))
    return out
