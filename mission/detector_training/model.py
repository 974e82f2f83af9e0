"""The cone network (torch): a compact CNN with a CenterNet head ("Objects as Points", Zhou,
Wang and Kraehenbuehl 2019), sized for a CPU.

Backbone: plain 3 x 3 conv + BatchNorm + ReLU stages at strides 2, 4, 8, 16, 32 (16 to 96
channels); a feature-pyramid-style top-down path (1 x 1 lateral convs, nearest 2x upsampling,
sums; Lin et al. 2017) back to stride 4; a 3 x 3 head conv and a 1 x 1 output of 10 channels
(heatmap logit, 5 colour logits, 2 offsets, 2 log sizes). With ``box_head`` > 0 the offsets
and sizes get a 3 x 3 conv of their own (``box_head`` channels), as CenterNet gives each
output its own head; the shipped model shares one (``box_head`` 0). ``ExportModel`` adds the
sigmoid / softmax so the ONNX output is what perception.detectors.learned.decode reads.
"""
from __future__ import annotations

import math

import torch
from torch import nn

OUT_CHANNELS = 10


def conv_bn(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride, 1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


class ConeNet(nn.Module):
    """Raw outputs (N, 10, H/4, W/4) for inputs (N, 3, H, W), H and W multiples of 32."""

    def __init__(self, width: int = 16, box_head: int = 0):
        super().__init__()
        self.width, self.box_head = int(width), int(box_head)
        c1, c2, c3, c4, c5 = width, int(1.5 * width), int(2.5 * width), 4 * width, 6 * width
        self.stage1 = nn.Sequential(conv_bn(3, c1, 2), conv_bn(c1, c2, 2), conv_bn(c2, c2))     # /4
        self.stage2 = nn.Sequential(conv_bn(c2, c3, 2), conv_bn(c3, c3))                        # /8
        self.stage3 = nn.Sequential(conv_bn(c3, c4, 2), conv_bn(c4, c4))                        # /16
        self.stage4 = nn.Sequential(conv_bn(c4, c5, 2), conv_bn(c5, c5))                        # /32
        f = 2 * width
        self.lat4, self.lat3 = nn.Conv2d(c5, f, 1), nn.Conv2d(c4, f, 1)
        self.lat2, self.lat1 = nn.Conv2d(c3, f, 1), nn.Conv2d(c2, f, 1)
        self.up = nn.Upsample(scale_factor=2, mode="nearest")
        shared = OUT_CHANNELS - 4 if box_head else OUT_CHANNELS
        self.head = nn.Sequential(conv_bn(f, f), nn.Conv2d(f, shared, 1))
        if box_head:
            self.box = nn.Sequential(conv_bn(f, box_head), nn.Conv2d(box_head, 4, 1))
        with torch.no_grad():
            self.head[-1].bias.zero_()
            self.head[-1].bias[0] = -math.log((1 - 0.05) / 0.05)    # heatmap prior 0.05

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        a = self.stage1(x)
        b = self.stage2(a)
        c = self.stage3(b)
        d = self.stage4(c)
        p = self.up(self.lat4(d)) + self.lat3(c)
        p = self.up(p) + self.lat2(b)
        p = self.up(p) + self.lat1(a)
        if self.box_head:
            return torch.cat([self.head(p), self.box(p)], dim=1)
        return self.head(p)

    @classmethod
    def from_state_dict(cls, state: dict) -> "ConeNet":
        """The network a ``state_dict`` was saved from (its width and box head read from the
        weights' shapes), with those weights loaded (strict: a mismatched file raises)."""
        width = int(state["stage1.0.0.weight"].shape[0])
        box = state.get("box.0.0.weight")
        net = cls(width, 0 if box is None else int(box.shape[0]))
        net.load_state_dict(state)
        return net


class ExportModel(nn.Module):
    """ConeNet with the output activations: heat sigmoid, colour softmax, offset sigmoid."""

    def __init__(self, net: ConeNet):
        super().__init__()
        self.net = net

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        o = self.net(x)
        return torch.cat([torch.sigmoid(o[:, 0:1]), torch.softmax(o[:, 1:6], dim=1),
                          torch.sigmoid(o[:, 6:8]), o[:, 8:10]], dim=1)


__all__ = ["ConeNet", "ExportModel", "OUT_CHANNELS"]
