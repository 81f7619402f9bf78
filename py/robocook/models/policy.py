"""RoboCook's self-supervised policy: from the dough as it is and a target, one tool's action in one forward pass.

Early fusion, as the reference: the current dough's 300 particles and the target's 300 make one cloud of 600 points,
each with its xyz (centred on the current dough's centroid, divided by 0.035 m), its outward normal and a label (0
current, 1 target). A PointNet++ backbone (single-scale grouping: two set abstractions and a group-all one) makes a
global feature; per action parameter a classification head picks one of its bins and a regression head gives the
offset from that bin's centre, limited to one bin's width. Translation-like parameters have 9 bins over the
training data's range; rotations 32, their offset head gives (cos, sin) of the offset's angle.

Smaller than the paper's, to train on two cores (``shared/reference/cpu-budgets.md``): a quarter of the widths by
default (``width_scale``), single- rather than multi-scale grouping, and the set abstractions' centres a fixed
spread of the points (every k-th) rather than farthest-point samples: the particles are Poisson-disk samples of the
surfaces already, so every k-th of them is spread out too, and the network needs no sampling loop. The card says so.

``forward(current, current_normals, target, target_normals)`` takes (B, 300, 3) each, world frame, and returns the
actions (B, P); :meth:`PolicyNet.heads` the logits and offsets the loss needs. TorchScript compiles it: the exported
file is what Rust loads.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import torch
from torch import Tensor, nn

from robocook._memory import keep_tensor_memory

SCALE_M = 0.035
"""The clouds' xyz are centred on the current dough's centroid and divided by this (the reference's)."""

ROTATION_BINS = 32
TRANSLATION_BINS = 9


@dataclass
class PolicyConfig:
    """The network's shape and its action space's bins; saved in the model card."""

    tool: str
    params: list[str]
    """The action's parameter names, in order."""
    rotation: list[bool]
    """Per parameter: an angle (True) or a translation-like value."""
    lo: list[float]
    """Per parameter: the lowest and highest value in the training data; the bins' centres span them."""
    hi: list[float]
    period: list[float] = field(default_factory=list)
    """Per angle: the period of the action in it (pi for a symmetric gripper's theta, 2 pi otherwise; 0 for
    translations): the rotation loss is -cos(error * 2 pi / period)."""
    width_scale: float = 0.25
    """Of the reference's widths (64-128, 128-256, 256-512-1024)."""
    n_points: int = 300
    centres: tuple[int, int] = (128, 32)
    radii: tuple[float, float] = (0.2, 0.4)
    """Of the set abstractions' balls, in the normalised units (x 0.035 m: 7 and 14 mm)."""
    nsample: tuple[int, int] = (32, 32)

    def __post_init__(self):
        p = len(self.params)
        if not (len(self.rotation) == len(self.lo) == len(self.hi) == p) or p == 0:
            raise ValueError("params, rotation, lo and hi: one entry each per parameter")
        if not self.period:
            self.period = [2 * math.pi if r else 0.0 for r in self.rotation]
        if len(self.period) != p:
            raise ValueError("period: one entry per parameter")
        if any(h < l for l, h in zip(self.lo, self.hi)):
            raise ValueError(f"lo must not exceed hi: {self.lo} {self.hi}")

    def bins(self) -> list[int]:
        return [ROTATION_BINS if r else TRANSLATION_BINS for r in self.rotation]

    def centres_of(self, i: int) -> list[float]:
        n = self.bins()[i]
        lo, hi = self.lo[i], self.hi[i]
        return [lo + (hi - lo) * k / (n - 1) for k in range(n)]

    def bin_width(self, i: int) -> float:
        """The spacing of parameter ``i``'s bin centres (at least 1e-6: a parameter the data holds fixed)."""
        return max((self.hi[i] - self.lo[i]) / (self.bins()[i] - 1), 1e-6)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["bins"] = self.bins()
        d["bin_centres"] = [self.centres_of(i) for i in range(len(self.params))]
        return d

    @staticmethod
    def from_dict(d: dict) -> "PolicyConfig":
        d = {k: v for k, v in d.items() if k not in ("bins", "bin_centres")}
        for k in ("centres", "radii", "nsample"):
            if k in d:
                d[k] = tuple(d[k])
        return PolicyConfig(**d)


def _mlp(sizes: list[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for a, b in zip(sizes[:-1], sizes[1:]):
        layers += [nn.Linear(a, b), nn.ReLU()]
    return nn.Sequential(*layers)


def _head(sizes: list[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for k, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
        layers.append(nn.Linear(a, b))
        if k < len(sizes) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class SetAbstraction(nn.Module):
    """PointNet++'s set abstraction: for each of ``centres`` points (every k-th of the input), its ``nsample`` nearest
    neighbours within ``radius`` (the nearest repeated where fewer are in the ball), their offsets from the centre and
    features through a shared MLP, max-pooled."""

    def __init__(self, centres: int, radius: float, nsample: int, sizes: list[int]):
        super().__init__()
        self.centres = centres
        self.radius = radius
        self.nsample = nsample
        self.mlp = _mlp(sizes)

    def forward(self, xyz: Tensor, feats: Tensor) -> tuple[Tensor, Tensor]:
        b, n, _ = xyz.shape
        idx = torch.linspace(0, n - 1, self.centres, device=xyz.device).round().long()
        centre = xyz[:, idx]  # (B, C, 3)
        d = torch.cdist(centre, xyz)  # (B, C, N)
        k = min(self.nsample, n)
        dist, nn_idx = torch.topk(d, k, dim=2, largest=False)  # nearest first
        # outside the ball: the nearest instead (PointNet++'s ball query fills with its first hit)
        nn_idx = torch.where(dist <= self.radius, nn_idx, nn_idx[:, :, :1].expand(-1, -1, k))
        flat = nn_idx.reshape(b, -1)
        g_xyz = torch.gather(xyz, 1, flat.unsqueeze(-1).expand(-1, -1, 3)).reshape(b, self.centres, k, 3)
        g_feat = torch.gather(feats, 1, flat.unsqueeze(-1).expand(-1, -1, feats.shape[-1]))
        g_feat = g_feat.reshape(b, self.centres, k, feats.shape[-1])
        local = torch.cat([(g_xyz - centre.unsqueeze(2)) / self.radius, g_feat], dim=-1)
        return centre, self.mlp(local).max(dim=2).values


class PolicyNet(nn.Module):
    """The policy network of one tool (see the module's docstring)."""

    def __init__(self, config: PolicyConfig):
        super().__init__()
        keep_tensor_memory()
        self.scale = float(SCALE_M)
        w = lambda c: max(4, int(round(c * config.width_scale)))  # noqa: E731
        in_feat = 4  # normal + label
        self.sa1 = SetAbstraction(config.centres[0], config.radii[0], config.nsample[0],
                                  [3 + in_feat, w(64), w(64), w(128)])
        self.sa2 = SetAbstraction(config.centres[1], config.radii[1], config.nsample[1],
                                  [3 + w(128), w(128), w(128), w(256)])
        self.sa3 = _mlp([3 + w(256), w(256), w(512), w(1024)])
        g = w(1024)
        bins = config.bins()
        self.cls = nn.ModuleList([_head([g, w(512), w(256), n]) for n in bins])
        self.reg = nn.ModuleList([_head([g, w(512), w(256), 2 * n if r else n])
                                  for n, r in zip(bins, config.rotation)])
        p = len(bins)
        m = max(bins)
        centres = torch.zeros(p, m)
        for i in range(p):
            c = torch.tensor(config.centres_of(i))
            centres[i, : len(c)] = c
        self.register_buffer("bin_centres", centres)
        # He initialisation, biases zero: with PyTorch's default (uniform over 1/sqrt(fan_in)) each ReLU layer shrank
        # the features' second moment six-fold, and nine layers on the global feature was the biases alone, the same
        # for every pair (its spread across pairs 2% of its size): the training sat on the marginals
        for m in self.modules():
            if isinstance(m, nn.Linear):
                nn.init.kaiming_normal_(m.weight, nonlinearity="relu")
                nn.init.zeros_(m.bias)
        self.register_buffer("bin_width", torch.tensor([config.bin_width(i) for i in range(p)]))
        self.register_buffer("n_bins", torch.tensor(bins))
        self.register_buffer("is_rotation", torch.tensor(config.rotation))
        self.register_buffer("period", torch.tensor(config.period, dtype=torch.float32))
        self.n_points = int(config.n_points)
        self.n_params = p

    @torch.jit.export
    def shape(self) -> list[int]:
        """``[n_points, n_params]``: what the Rust side checks the card against."""
        return [self.n_points, self.n_params]

    def encode(self, current: Tensor, current_normals: Tensor, target: Tensor, target_normals: Tensor) -> Tensor:
        centre = current.mean(dim=1, keepdim=True)
        xyz = torch.cat([current, target], dim=1) - centre
        xyz = xyz / self.scale
        b, n = current.shape[0], current.shape[1]
        label = torch.cat([torch.zeros(b, n, 1, device=xyz.device), torch.ones(b, target.shape[1], 1,
                                                                               device=xyz.device)], dim=1)
        feats = torch.cat([torch.cat([current_normals, target_normals], dim=1), label], dim=-1)
        c1, f1 = self.sa1(xyz, feats)
        c2, f2 = self.sa2(c1, f1)
        return self.sa3(torch.cat([c2, f2], dim=-1)).max(dim=1).values

    def heads(self, current: Tensor, current_normals: Tensor, target: Tensor,
              target_normals: Tensor) -> tuple[list[Tensor], list[Tensor]]:
        """Per parameter: the bins' logits (B, n) and offsets (B, n), in the parameter's units, within one bin's
        width of the bin's centre."""
        g = self.encode(current, current_normals, target, target_normals)
        logits: list[Tensor] = []
        offsets: list[Tensor] = []
        i = 0
        for cls, reg in zip(self.cls, self.reg):
            logits.append(cls(g))
            raw = reg(g)
            n = int(self.n_bins[i])
            width = self.bin_width[i]
            if bool(self.is_rotation[i]):
                cs = raw.reshape(raw.shape[0], n, 2)
                angle = torch.atan2(cs[..., 1], cs[..., 0])  # (-pi, pi]
                offsets.append(angle / math.pi * width)
            else:
                offsets.append(torch.tanh(raw) * width)
            i += 1
        return logits, offsets

    def forward(self, current: Tensor, current_normals: Tensor, target: Tensor, target_normals: Tensor) -> Tensor:
        logits, offsets = self.heads(current, current_normals, target, target_normals)
        out: list[Tensor] = []
        i = 0
        for lg, off in zip(logits, offsets):
            n = int(self.n_bins[i])
            best = lg.argmax(dim=1, keepdim=True)
            centre = self.bin_centres[i, :n][best.squeeze(1)]
            out.append(centre + off.gather(1, best).squeeze(1))
            i += 1
        return torch.stack(out, dim=1)


def nearest_two(config: PolicyConfig, i: int, values: Tensor) -> tuple[Tensor, Tensor]:
    """The two bins nearest each of ``values`` (B,) of parameter ``i``: their indices (B, 2), nearest first."""
    c = torch.tensor(config.centres_of(i), dtype=values.dtype)
    d = (values.unsqueeze(1) - c.unsqueeze(0)).abs()
    return torch.topk(d, 2, dim=1, largest=False).indices, c


def loss(cfg: PolicyConfig, logits: list[Tensor], offsets: list[Tensor], actions: Tensor) -> tuple[Tensor, dict]:
    """The reference's loss: cross-entropy on each parameter's nearest bin, plus the regression of the two nearest
    bins' offsets (half each): SmoothL1 over the bin width for translations, -cos(error * 2 pi / period) for angles.
    Returns the loss and per-parameter terms."""
    total = actions.new_zeros(())
    parts: dict[str, float] = {}
    for i, name in enumerate(cfg.params):
        two, centres = nearest_two(cfg, i, actions[:, i])
        ce = nn.functional.cross_entropy(logits[i], two[:, 0])
        pred = centres[two] + offsets[i].gather(1, two)  # (B, 2)
        err = pred - actions[:, i: i + 1]
        if cfg.rotation[i]:
            reg = (1.0 - torch.cos(err * 2 * math.pi / cfg.period[i])).mean()
        else:
            reg = nn.functional.smooth_l1_loss(err / cfg.bin_width(i), torch.zeros_like(err))
        total = total + ce + reg
        parts[name] = float(ce.detach() + reg.detach())
    return total, parts
