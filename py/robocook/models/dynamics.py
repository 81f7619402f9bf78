"""RoboCook's learned dynamics: an interaction network (DPI-Net / PropNet style) over the dough's 300 particles and
the held tool's particles, predicting where the dough goes while the tool moves.

One step of the model takes the dough (B, N, 3) with its outward normals, the tool's particles at the END of the step
(B, M, 3), the tool's motion over the step as its ``t`` per-keyframe displacements (B, M, 3t) (temporal abstraction:
one step jumps ``t`` keyframes), and the step's graph: ``edge_index`` (2, E), senders then receivers, over the B
scenes' nodes flattened as ``b * (N + M) + i`` (dough ``[0, N)``, tool ``[N, N + M)``), built by
:func:`robocook.graph.radius_graph_batch` (Rust) with the tool at its end-of-step pose. It returns the dough after the
step. Normals and graphs are not part of the network: they are recomputed on the predicted dough before each step,
by the same Rust code in training (Python) and at run time (``robocook-planner`` through ``tch``).

The network is written so that ``torch.jit.script`` compiles it: the exported TorchScript file is what Rust loads.
Parameters follow ``shared/reference/robocook-parameters.md`` ("Dynamics GNN"); where they differ it says so below.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import Tensor, nn

from robocook._memory import keep_tensor_memory

POS_MEAN = (0.4, -0.1, 0.02)
"""Normalisation of positions (world frame, m): the reference's mean and std."""
POS_STD = (0.017, 0.017, 0.01)
DISP_MEAN = 1e-5
"""Normalisation of per-keyframe displacements (tool inputs and the predicted motion), m."""
DISP_STD = 3e-4
MOTION_CLAMP_M = 0.005
"""The predicted motion of a particle is clamped to +- t * this per step, m."""

DOUGH, FLOOR, TOOL0 = 0, 1, 2
"""Particle groups: dough, floor (no floor particles are used: the reference's floor nodes have no edges), then one
group per tool part (two for a gripper's fingers)."""


@dataclass
class DynamicsConfig:
    """Everything that fixes a dynamics network's shape and its inputs (saved in the model card)."""

    tool: str
    part_sizes: list[int]
    """Particles of each tool part, in the dataset's order (perception lists the parts in catalogue order)."""
    tool_radius_m: float
    """Tool-to-dough edge radius of the graph (the catalogue's ``dough_radius_m``)."""
    t: int = 1
    """Temporal abstraction: keyframes per step (3 for grippers, 1 otherwise)."""
    rigid: bool = False
    """With the rigid head (grippers)."""
    width: int = 150
    psteps: int = 2
    n_dough: int = 300
    dough_radius_m: float = 0.01
    max_tool_neighbors: int = 4
    normal_radius_m: float = 0.01
    normal_k: int = 8

    @property
    def n_tool(self) -> int:
        return int(sum(self.part_sizes))

    def to_dict(self) -> dict:
        return asdict(self)

    @staticmethod
    def for_tool(tool: str, **overrides) -> "DynamicsConfig":
        """The reference's configuration of ``tool`` (one of the nine with a model), ``overrides`` applied."""
        from robocook import _native

        info = _native.tool_info(tool)
        if info["dough_radius_m"] <= 0:
            raise ValueError(f"{tool} has no dynamics model (only grippers, presses, punches and rollers do)")
        gripper = info["category"] == "gripper"
        kw = dict(tool=tool, part_sizes=list(info["part_sizes"]), tool_radius_m=float(info["dough_radius_m"]),
                  t=3 if gripper else 1, rigid=gripper)
        kw.update(overrides)
        return DynamicsConfig(**kw)


def _mlp(sizes: list[int], relu_last: bool) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2 or relu_last:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


def _quat_to_matrix(q: Tensor) -> Tensor:
    """(B, 4) unit quaternions (w, x, y, z) to (B, 3, 3) rotation matrices."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return torch.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    ], dim=1).view(-1, 3, 3)


class DynamicsGNN(nn.Module):
    """The interaction network. Encoders: 3-layer MLPs of ``width`` (ReLU after every layer) for particles and
    relations; ``psteps`` propagation steps (messages summed at the receivers, residual particle updates); a non-rigid
    head (width-width-width-3) per dough particle and, for grippers, a rigid head (the dough's pooled effect to a
    rotation about the dough's centre and a translation) added to it; de-normalised, clamped to +- t * 5 mm, and zero
    for a scene with no tool-dough edge.

    Node input: group one-hot, the normalised state (position, normal) minus the dough's normalised centre for dough
    (zero for tool particles), and the tool's t normalised displacements (zero for dough). Edge input: receiver and
    sender one-hots, normalised state difference, group difference. Differences from the reference: no physics
    parameter input (one material here), tool particles carry zero normals, and the rigid head pools by the mean,
    not the sum, of the dough's effects (the same information, better scaled)."""

    def __init__(self, config: DynamicsConfig):
        super().__init__()
        keep_tensor_memory()
        self.n_dough = int(config.n_dough)
        self.n_tool = int(config.n_tool)
        self.t = int(config.t)
        self.psteps = int(config.psteps)
        self.rigid = bool(config.rigid)
        self.n_groups = TOOL0 + len(config.part_sizes)
        w = int(config.width)
        node_in = self.n_groups + 6 + 3 * self.t
        edge_in = 3 * self.n_groups + 6
        self.particle_encoder = _mlp([node_in, w, w, w], relu_last=True)
        self.relation_encoder = _mlp([edge_in, w, w, w], relu_last=True)
        self.relation_propagator = _mlp([3 * w, w], relu_last=True)
        self.particle_propagator = nn.Linear(2 * w, w)
        self.non_rigid = _mlp([w, w, w, 3], relu_last=False)
        self.rigid_head = _mlp([w, w, w, 7], relu_last=False)
        groups = [DOUGH] * self.n_dough
        for k, n in enumerate(config.part_sizes):
            groups += [TOOL0 + k] * int(n)
        self.register_buffer("groups", torch.tensor(groups, dtype=torch.int64), persistent=True)
        self.register_buffer("pos_mean", torch.tensor(POS_MEAN, dtype=torch.float32), persistent=True)
        self.register_buffer("pos_std", torch.tensor(POS_STD, dtype=torch.float32), persistent=True)
        self.disp_mean = float(DISP_MEAN)
        self.disp_std = float(DISP_STD)
        self.clamp_m = float(MOTION_CLAMP_M * config.t)

    @torch.jit.export
    def shape(self) -> list[int]:
        """[n_dough, n_tool, t]: what the Rust loader checks against the model card."""
        return [self.n_dough, self.n_tool, self.t]

    def forward(self, dough: Tensor, dough_normals: Tensor, tool: Tensor, tool_disp: Tensor,
                edge_index: Tensor) -> Tensor:
        b, n, m = dough.shape[0], self.n_dough, self.n_tool
        if dough.shape[1] != n or tool.shape[1] != m or tool_disp.shape[2] != 3 * self.t:
            raise ValueError("dynamics input shapes do not match the model: dough (B, n_dough, 3), tool (B, n_tool, 3)"
                             " and tool_disp (B, n_tool, 3 t) expected")
        nodes = n + m
        onehot = nn.functional.one_hot(self.groups, self.n_groups).to(dough.dtype)  # (T, G)
        onehot = onehot.unsqueeze(0).expand(b, nodes, self.n_groups)
        dough_s = torch.cat([(dough - self.pos_mean) / self.pos_std, dough_normals], dim=2)
        tool_s = torch.cat([(tool - self.pos_mean) / self.pos_std, torch.zeros_like(tool)], dim=2)
        state = torch.cat([dough_s, tool_s], dim=1)  # (B, T, 6)
        offset = torch.cat([dough_s - dough_s.mean(dim=1, keepdim=True), torch.zeros_like(tool_s)], dim=1)
        disp = torch.cat([torch.zeros(b, n, 3 * self.t, dtype=dough.dtype, device=dough.device),
                          (tool_disp - self.disp_mean) / self.disp_std], dim=1)
        node_in = torch.cat([onehot, offset, disp], dim=2).reshape(b * nodes, -1)
        flat_state = state.reshape(b * nodes, 6)
        flat_onehot = onehot.reshape(b * nodes, self.n_groups)
        send, recv = edge_index[0], edge_index[1]
        # index_select rather than x[idx]: the same gather by a contiguous-rows kernel, several times faster here
        onehot_r, onehot_s = flat_onehot.index_select(0, recv), flat_onehot.index_select(0, send)
        edge_in = torch.cat([onehot_r, onehot_s, flat_state.index_select(0, recv) - flat_state.index_select(0, send),
                             onehot_r - onehot_s], dim=1)

        p_enc = self.particle_encoder(node_in)
        r_enc = self.relation_encoder(edge_in)
        # The propagators' linear layers, split by the blocks of their concatenated inputs: W [r, e_recv, e_send]
        # = W_r r + (W_recv e)[recv] + (W_send e)[send], so the per-edge product with the relation encoding is done
        # once rather than each step, the effects are projected per particle (T rows) before they are gathered per
        # edge (E rows, about ten times more), and no (E, 3 w) concatenation is built. The same function as the
        # reference's Linear over the concatenation, with the same weights, in about a third of the edge work.
        w = p_enc.shape[1]
        rprop = self.relation_propagator[0]
        w_rel, w_recv, w_send = rprop.weight[:, :w], rprop.weight[:, w:2 * w], rprop.weight[:, 2 * w:]
        rel_part = torch.addmm(rprop.bias, r_enc, w_rel.t())
        part = self.particle_propagator
        w_enc, w_agg = part.weight[:, :w], part.weight[:, w:]
        enc_part = torch.addmm(part.bias, p_enc, w_enc.t())
        effect = p_enc
        for _ in range(self.psteps):
            msg = rel_part + torch.mm(effect, w_recv.t()).index_select(0, recv)
            msg = torch.relu_(msg.add_(torch.mm(effect, w_send.t()).index_select(0, send)))
            agg = torch.zeros_like(effect).index_add_(0, recv, msg)
            effect = torch.relu(enc_part + torch.mm(agg, w_agg.t()) + effect)

        dough_effect = effect.view(b, nodes, -1)[:, :n]
        motion = self.non_rigid(dough_effect) * self.disp_std + self.disp_mean
        if self.rigid:
            out = self.rigid_head(dough_effect.mean(dim=1))  # (B, 7)
            identity = torch.tensor([1.0, 0.0, 0.0, 0.0], dtype=dough.dtype, device=dough.device)
            q = out[:, :4] + identity
            q = q / (q * q).sum(dim=1, keepdim=True).sqrt().clamp_min(1e-8)
            rot = _quat_to_matrix(q)
            centre = dough.mean(dim=1, keepdim=True)
            rel = dough - centre
            moved = torch.bmm(rel, rot.transpose(1, 2)) + centre + (out[:, 4:] * self.disp_std).unsqueeze(1)
            motion = motion + (moved - dough)
        motion = motion.clamp(-self.clamp_m, self.clamp_m)
        # a scene whose dough no tool particle reaches does not move
        tool_edge = (send % nodes) >= n
        touched = torch.zeros(b, dtype=dough.dtype, device=dough.device).index_add_(
            0, recv[tool_edge] // nodes, torch.ones_like(recv[tool_edge], dtype=dough.dtype))
        gate = (touched > 0).to(dough.dtype).view(b, 1, 1)
        return dough + motion * gate


def step_graph(config: DynamicsConfig, dough, tool_end):
    """The graph and dough normals of one step, for B scenes: dough (B, N, 3), tool_end (B, M, 3) float32 numpy
    (the tool at the step's end). Returns (normals (B, N, 3) float32, edge_index (2, E) int64), both numpy, computed
    by the same Rust code ``robocook-planner`` uses."""
    import numpy as np

    from robocook import graph

    dough = np.ascontiguousarray(dough, dtype=np.float32)
    tool_end = np.ascontiguousarray(tool_end, dtype=np.float32)
    normals = np.stack([graph.normals(d, config.normal_radius_m, config.normal_k) for d in dough])
    edge_index, _ = graph.radius_graph_batch(dough, tool_end, tool_radius=config.tool_radius_m,
                                             dough_radius=config.dough_radius_m,
                                             max_tool_neighbors=config.max_tool_neighbors)
    return normals, edge_index


def tool_displacements(tool: Tensor, t: int) -> Tensor:
    """(B, t + 1, M, 3) tool keyframes of one step (its start and t more) to the step's (B, M, 3 t) input."""
    d = tool[:, 1:] - tool[:, :-1]  # (B, t, M, 3)
    return d.permute(0, 2, 1, 3).reshape(tool.shape[0], tool.shape[2], 3 * t)


def rollout(model: nn.Module, config: DynamicsConfig, dough: Tensor, tool: Tensor) -> list[Tensor]:
    """Roll the model out: dough (B, N, 3) at the first keyframe, tool (B, S t + 1, M, 3) the tool at that keyframe
    and each later one. Returns the S predicted doughs (B, N, 3), one per step of t keyframes. Gradients flow through
    the positions (graphs and normals are rebuilt, without gradient, from each prediction)."""
    t = config.t
    steps = (tool.shape[1] - 1) // t
    if steps < 1 or (tool.shape[1] - 1) % t:
        raise ValueError(f"tool keyframes: S * {t} + 1 expected, got {tool.shape[1]}")
    out = []
    cur = dough
    for s in range(steps):
        seg = tool[:, s * t: s * t + t + 1]
        normals, edge_index = step_graph(config, cur.detach().cpu().numpy(), seg[:, -1].cpu().numpy())
        cur = model(cur, torch.from_numpy(normals), seg[:, -1], tool_displacements(seg, t),
                    torch.from_numpy(edge_index))
        out.append(cur)
    return out
