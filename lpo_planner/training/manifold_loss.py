"""A differentiable constraint residual for training the CVAE's decoder towards the manifold.

The paper's CVAE learns the manifold from samples only; its decodes land off the manifold and
are projected. On the closed chain they land far off (median ||h(D(z))|| about 2), so the
projected configuration, which the validity and distance labels describe, is a rough
function of z. ``ManifoldResidual`` gives a squared residual r(q, c) >= 0 in torch, batched,
zero exactly on the constraint manifold, so that training can add ``w * mean r(D(z, c), c)``
over posterior and prior decodes (``CVAEConfig.manifold_weight``; our addition, 0 = the
paper's loss).

Residuals (positions in metres, rotations as unit-vector or matrix differences):

* orientation: ||R_hand u - a||^2 for the constrained axis u and its world target a;
* closed chain: ||p_lr - p_c||^2 + ||R_lr - R_c||_F^2 / 2 with M_lr = T_left^-1 T_right and
  T_c the hand-to-hand transform of the condition (``constraints.hand_to_hand_transform``);
* closed chain + level: the above plus ||R_left n_c - e_z||^2 for the tray normal n_c in the
  left hand frame (``constraints.tray_placement``).
"""

from __future__ import annotations

import torch

from ..constraints import ClosedChainConstraint, ClosedChainLevelConstraint, OrientationConstraint
from ..envelope import TorchKinematics
from ..scenarios import Scenario


def _rot_x(angle: torch.Tensor) -> torch.Tensor:
    """Rx(angle) for a batch of angles (B,) -> (B, 3, 3)."""
    c, s = torch.cos(angle), torch.sin(angle)
    one, zero = torch.ones_like(c), torch.zeros_like(c)
    return torch.stack([one, zero, zero, zero, c, -s, zero, s, c], dim=-1).reshape(-1, 3, 3)


class ManifoldResidual:
    """r(q, c) for a scenario's constraint: q (B, nq) radians, c (B, l) -> (B,), differentiable."""

    def __init__(self, scenario: Scenario, dtype: torch.dtype = torch.float32) -> None:
        self.constraint = con = scenario.constraint
        robot = scenario.robot
        self.kin = TorchKinematics(robot, dtype)
        model = robot.model

        def frame(frame_id: int) -> tuple[int, torch.Tensor, torch.Tensor]:
            f = model.frames[frame_id]
            return (int(f.parentJoint), torch.as_tensor(f.placement.rotation, dtype=dtype),
                    torch.as_tensor(f.placement.translation, dtype=dtype))

        if isinstance(con, OrientationConstraint):
            self.frames = [frame(con.frame_id)]
            self.local_axis = torch.as_tensor(con.local_axis, dtype=dtype)
            self.world_axis = torch.as_tensor(con.world_axis, dtype=dtype)
        elif isinstance(con, ClosedChainConstraint):
            self.frames = [frame(con.left_id), frame(con.right_id)]
        else:
            raise ValueError(f"no torch residual for {type(con).__name__}")

    def _frames(self, q: torch.Tensor) -> list[tuple[torch.Tensor, torch.Tensor]]:
        rot, pos = self.kin.joint_transforms(q)
        out = []
        for joint, fr, ft in self.frames:
            r_j, p_j = rot[:, joint], pos[:, joint]
            out.append((r_j @ fr, p_j + (r_j @ ft[:, None]).squeeze(-1)))
        return out

    def __call__(self, q: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
        con = self.constraint
        if isinstance(con, OrientationConstraint):
            (rot, _), = self._frames(q)
            return ((rot @ self.local_axis - self.world_axis) ** 2).sum(-1)
        (r_l, p_l), (r_r, p_r) = self._frames(q)
        d1, d2, th = c[:, 0], c[:, 1], c[:, 2]
        length = d1 + 2.0 * d2 * torch.cos(th)
        p_c = torch.stack([torch.zeros_like(length), length * torch.sin(th), length * torch.cos(th)], dim=-1)
        r_c = _rot_x(torch.pi - 2.0 * th)
        r_lt = r_l.transpose(-1, -2)
        r_lr = r_lt @ r_r
        p_lr = (r_lt @ (p_r - p_l)[..., None]).squeeze(-1)
        res = ((p_lr - p_c) ** 2).sum(-1) + 0.5 * ((r_lr - r_c) ** 2).sum((-1, -2))
        if isinstance(con, ClosedChainLevelConstraint):
            normal_local = _rot_x(-(torch.pi / 2 + th))[:, :, 2]  # tray normal in the left hand frame
            normal = (r_l @ normal_local[..., None]).squeeze(-1)
            res = res + ((normal - torch.tensor([0.0, 0.0, 1.0], dtype=q.dtype)) ** 2).sum(-1)
        return res
