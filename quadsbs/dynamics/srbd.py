"""Batched single-rigid-body dynamics (the paper's eq. 1) in PyTorch.

State ``x`` (..., 12): CoM position p and velocity v (world), Euler ZYX angles (roll, pitch, yaw), body
angular rate w. Forces (..., 4, 3) are world-frame ground reaction forces at the four feet, leg order
FL, FR, RL, RR; contact flags (..., 4) switch them on or off; foot positions (4, 3) or (..., 4, 3), world.

    p' = v
    v' = (1/m) sum_i c_i f_i + g
    Theta' = E'^-1(Theta) w
    w' = I^-1 (R^T sum_i c_i (r_i - p) x f_i - w x I w)

Every leading dimension is a batch dimension (samples); nothing loops over them.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from quadsbs.robots.description import GRAVITY


@dataclass
class RigidBody:
    """Constant parameters of the rigid body, as tensors on the rollout's device."""

    mass: float
    inertia: torch.Tensor  # (3, 3) body frame
    inertia_inverse: torch.Tensor  # (3, 3)
    gravity: torch.Tensor  # (3,)
    # The same matrices as Python floats: constants that torch.compile bakes into the rollout kernel.
    inertia_values: tuple[tuple[float, ...], ...] = ()
    inertia_inverse_values: tuple[tuple[float, ...], ...] = ()

    @classmethod
    def create(cls, mass: float, inertia, device: torch.device | str = "cpu",
               dtype: torch.dtype = torch.float32) -> RigidBody:
        inertia = torch.as_tensor(inertia, dtype=torch.float64)
        inverse = torch.linalg.inv(inertia)
        return cls(mass=float(mass), inertia=inertia.to(device=device, dtype=dtype),
                   inertia_inverse=inverse.to(device=device, dtype=dtype),
                   gravity=torch.tensor([0.0, 0.0, -GRAVITY], device=device, dtype=dtype),
                   inertia_values=tuple(map(tuple, inertia.tolist())),
                   inertia_inverse_values=tuple(map(tuple, inverse.tolist())))


def rotation_matrix(euler: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) body-to-world rotation R_z(yaw) R_y(pitch) R_x(roll) of (..., 3) Euler angles."""
    cr, cp, cy = torch.cos(euler).unbind(-1)
    sr, sp, sy = torch.sin(euler).unbind(-1)
    rows = [
        cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr,
        sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr,
        -sp, cp * sr, cp * cr,
    ]
    return torch.stack(rows, dim=-1).reshape(*euler.shape[:-1], 3, 3)


def euler_rates(euler: torch.Tensor, angular_rate: torch.Tensor) -> torch.Tensor:
    """Theta' = E'^-1 w: Euler ZYX rates from the body angular rate."""
    roll, pitch = euler[..., 0], euler[..., 1]
    sr, cr = torch.sin(roll), torch.cos(roll)
    tp, cp = torch.tan(pitch), torch.cos(pitch)
    wx, wy, wz = angular_rate.unbind(-1)
    return torch.stack([wx + (sr * wy + cr * wz) * tp, cr * wy - sr * wz, (sr * wy + cr * wz) / cp], dim=-1)


def contact_wrench(forces: torch.Tensor, contact: torch.Tensor,
                   feet: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Total force and moment about the world origin, (..., 3) each, of the active foot forces."""
    active = forces * contact.unsqueeze(-1)
    return active.sum(dim=-2), torch.linalg.cross(feet.expand_as(active), active, dim=-1).sum(dim=-2)


def world_to_body(euler: torch.Tensor, vector: torch.Tensor) -> torch.Tensor:
    """R^T v for R = R_z(yaw) R_y(pitch) R_x(roll): three planar rotations, no 3 x 3 matrices."""
    cr, cp, cy = torch.cos(euler).unbind(-1)
    sr, sp, sy = torch.sin(euler).unbind(-1)
    x, y, z = vector.unbind(-1)
    x, y = cy * x + sy * y, cy * y - sy * x  # undo yaw
    x, z = cp * x - sp * z, sp * x + cp * z  # undo pitch
    y, z = cr * y + sr * z, cr * z - sr * y  # undo roll
    return torch.stack([x, y, z], dim=-1)


def _times_matrix(vectors: torch.Tensor, matrix: torch.Tensor) -> torch.Tensor:
    """matrix @ v for (..., 3) vectors, as a broadcast product: no matmul, so torch.compile can fuse it."""
    return (vectors.unsqueeze(-2) * matrix).sum(dim=-1)


def derivative_from_wrench(body: RigidBody, position: torch.Tensor, velocity: torch.Tensor, euler: torch.Tensor,
                           rate: torch.Tensor, force: torch.Tensor, moment: torch.Tensor
                           ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """(p', v', Theta', w') under a total ``force`` and a ``moment`` about the world origin, all (..., 3)."""
    acceleration = force / body.mass + body.gravity
    torque_body = world_to_body(euler, moment - torch.linalg.cross(position, force, dim=-1))  # about the CoM
    momentum = _times_matrix(rate, body.inertia)
    rate_dot = _times_matrix(torque_body - torch.linalg.cross(rate, momentum, dim=-1), body.inertia_inverse)
    return velocity, acceleration, euler_rates(euler, rate), rate_dot


def derivative(body: RigidBody, state: torch.Tensor, forces: torch.Tensor, contact: torch.Tensor,
               feet: torch.Tensor) -> torch.Tensor:
    """x' for (..., 12) states, (..., 4, 3) forces, (..., 4) contact flags and (4, 3) foot positions."""
    parts = derivative_from_wrench(body, *state.split(3, dim=-1), *contact_wrench(forces, contact, feet))
    return torch.cat(parts, dim=-1)


def step(body: RigidBody, state: torch.Tensor, forces: torch.Tensor, contact: torch.Tensor,
         feet: torch.Tensor, dt: float) -> torch.Tensor:
    """One explicit-Euler step (the reference implementation's integrator)."""
    return state + dt * derivative(body, state, forces, contact, feet)


def rollout(body: RigidBody, state: torch.Tensor, forces: torch.Tensor, feet: torch.Tensor, dt: float) -> torch.Tensor:
    """States (N, 12, K) after each of N explicit-Euler steps (the same integrator as ``step``).

    Samples are the last dimension throughout, so every operation runs over contiguous K-vectors:
    ``state`` (12,) or (12, K), ``forces`` (N, 4, 3, K) world-frame foot forces already zero in swing,
    ``feet`` (4, 3), fixed over the horizon. The step is written as scalar expressions of K-vectors,
    which torch.compile turns into one loop over samples with the horizon unrolled inside.
    """
    horizon, k = forces.shape[0], forces.shape[-1]
    state = state.reshape(12, -1).expand(12, k)
    total = forces.sum(dim=1)  # (N, 3, K)
    moment = torch.linalg.cross(feet[None, :, :, None], forces, dim=2).sum(dim=1)  # about the world origin
    m, (_, _, g) = body.mass, body.gravity.unbind(0)
    (i00, i01, i02), (i10, i11, i12), (i20, i21, i22) = body.inertia_values
    (j00, j01, j02), (j10, j11, j12), (j20, j21, j22) = body.inertia_inverse_values
    px, py, pz, vx, vy, vz, roll, pitch, yaw, wx, wy, wz = state.unbind(0)
    states = []
    for n in range(horizon):
        fx, fy, fz = total[n].unbind(0)
        mx, my, mz = moment[n].unbind(0)
        tx, ty, tz = mx - (py * fz - pz * fy), my - (pz * fx - px * fz), mz - (px * fy - py * fx)  # about the CoM
        cr, cp, cy = torch.cos(roll), torch.cos(pitch), torch.cos(yaw)
        sr, sp, sy = torch.sin(roll), torch.sin(pitch), torch.sin(yaw)
        tx, ty = cy * tx + sy * ty, cy * ty - sy * tx  # R^T: undo yaw, then pitch, then roll
        tx, tz = cp * tx - sp * tz, sp * tx + cp * tz
        ty, tz = cr * ty + sr * tz, cr * tz - sr * ty
        hx, hy, hz = i00 * wx + i01 * wy + i02 * wz, i10 * wx + i11 * wy + i12 * wz, i20 * wx + i21 * wy + i22 * wz
        ux, uy, uz = tx - (wy * hz - wz * hy), ty - (wz * hx - wx * hz), tz - (wx * hy - wy * hx)  # tau - w x I w
        lever = (sr * wy + cr * wz) / cp
        px, py, pz = px + dt * vx, py + dt * vy, pz + dt * vz
        vx, vy, vz = vx + (dt / m) * fx, vy + (dt / m) * fy, vz + dt * (fz / m + g)
        roll, pitch, yaw = roll + dt * (wx + lever * sp), pitch + dt * (cr * wy - sr * wz), yaw + dt * lever
        wx, wy, wz = (wx + dt * (j00 * ux + j01 * uy + j02 * uz), wy + dt * (j10 * ux + j11 * uy + j12 * uz),
                      wz + dt * (j20 * ux + j21 * uy + j22 * uz))
        states.append(torch.stack([px, py, pz, vx, vy, vz, roll, pitch, yaw, wx, wy, wz]))
    return torch.stack(states)
