"""RoboCook's tool classifier: from the dough as it is and a target, which of the 15 tools to use next.

Late fusion, as the reference: the current cloud and the target cloud each go through their own PointNet++ tower
(the policy's set abstractions, :class:`robocook.models.policy.SetAbstraction`), the two global features are
concatenated, and a classification head (FC, batch norm, dropout 0.4; FC, dropout 0.5; FC) scores the 15 classes
in the catalogue's order (``robocook_core::ToolKind::ALL``). Both clouds are centred on the current dough's centroid
and divided by the current dough's largest distance from it, as the reference's.

Smaller than the paper's, to train on two cores: the clouds are the perceived 300 particles with their outward
normals (the reference: 4,096 raw points with their colour, which the particles' pipeline does not keep), a quarter
of the widths by default, single-scale grouping. The card says so.

``forward(current, current_normals, target, target_normals)`` takes (B, 300, 3) each, world frame, and returns the
15 classes' probabilities (B, 15); :meth:`ClassifierNet.logits` the scores the loss needs.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field

import torch
from torch import Tensor, nn

import robocook

from robocook._memory import keep_tensor_memory
from robocook.models.policy import SetAbstraction, _mlp

TOOLS = list(robocook.TOOLS)
"""The 15 classes: the Rust catalogue's tools in its order (``ToolKind::ALL``; the Rust side checks a card's list
against it)."""


@dataclass
class ClassifierConfig:
    """The network's shape; saved in the model card."""

    classes: list[str] = field(default_factory=lambda: list(TOOLS))
    width_scale: float = 0.25
    """Of the reference's widths (towers 64-128, 128-256, 256-512-1024; head 512, 256)."""
    n_points: int = 300
    centres: tuple[int, int] = (128, 32)
    radii: tuple[float, float] = (0.2, 0.4)
    """Of the set abstractions' balls, in units of the current dough's largest radius."""
    nsample: tuple[int, int] = (32, 32)
    tool: str = "tool_classifier"
    """The exported files' name (``models/classifier/<tool>.{pt,json}``)."""

    def __post_init__(self):
        if len(self.classes) < 2 or len(set(self.classes)) != len(self.classes):
            raise ValueError(f"classes: at least two, each once; got {self.classes}")
        if not self.width_scale > 0:
            raise ValueError(f"width_scale: > 0, got {self.width_scale}")

    def to_dict(self) -> dict:
        return asdict(self)

    @staticmethod
    def from_dict(d: dict) -> "ClassifierConfig":
        d = dict(d)
        for k in ("centres", "radii", "nsample"):
            if k in d:
                d[k] = tuple(d[k])
        return ClassifierConfig(**d)


class Tower(nn.Module):
    """One cloud's PointNet++: two set abstractions and a group-all one, features the normals."""

    def __init__(self, config: ClassifierConfig):
        super().__init__()
        w = lambda c: max(4, int(round(c * config.width_scale)))  # noqa: E731
        self.sa1 = SetAbstraction(config.centres[0], config.radii[0], config.nsample[0], [3 + 3, w(64), w(64), w(128)])
        self.sa2 = SetAbstraction(config.centres[1], config.radii[1], config.nsample[1],
                                  [3 + w(128), w(128), w(128), w(256)])
        self.sa3 = _mlp([3 + w(256), w(256), w(512), w(1024)])
        self.out = w(1024)

    def forward(self, xyz: Tensor, normals: Tensor) -> Tensor:
        c1, f1 = self.sa1(xyz, normals)
        c2, f2 = self.sa2(c1, f1)
        return self.sa3(torch.cat([c2, f2], dim=-1)).max(dim=1).values


class ClassifierNet(nn.Module):
    """The tool classifier (see the module's docstring)."""

    def __init__(self, config: ClassifierConfig):
        super().__init__()
        keep_tensor_memory()
        w = lambda c: max(4, int(round(c * config.width_scale)))  # noqa: E731
        self.current = Tower(config)
        self.target = Tower(config)
        g = self.current.out + self.target.out
        self.head = nn.Sequential(nn.Linear(g, w(512)), nn.BatchNorm1d(w(512)), nn.ReLU(), nn.Dropout(0.4),
                                  nn.Linear(w(512), w(256)), nn.ReLU(), nn.Dropout(0.5),
                                  nn.Linear(w(256), len(config.classes)))
        # He initialisation, biases zero, as the policy's (PyTorch's default shrinks ReLU features layer by layer)
        for m in self.modules():
            if isinstance(m, nn.Linear):
                nn.init.kaiming_normal_(m.weight, nonlinearity="relu")
                nn.init.zeros_(m.bias)
        self.n_points = int(config.n_points)
        self.n_classes = len(config.classes)

    @torch.jit.export
    def shape(self) -> list[int]:
        """``[n_points, n_classes]``: what the Rust side checks the card against."""
        return [self.n_points, self.n_classes]

    def logits(self, current: Tensor, current_normals: Tensor, target: Tensor, target_normals: Tensor) -> Tensor:
        centre = current.mean(dim=1, keepdim=True)
        scale = torch.linalg.vector_norm(current - centre, dim=2).max(dim=1).values.clamp_min(1e-3).view(-1, 1, 1)
        f_cur = self.current((current - centre) / scale, current_normals)
        f_tgt = self.target((target - centre) / scale, target_normals)
        return self.head(torch.cat([f_cur, f_tgt], dim=1))

    def forward(self, current: Tensor, current_normals: Tensor, target: Tensor, target_normals: Tensor) -> Tensor:
        return torch.softmax(self.logits(current, current_normals, target, target_normals), dim=1)
