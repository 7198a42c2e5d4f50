"""Batched single-rigid-body dynamics (the paper's eq. 1) in PyTorch.

State ``x`` (..., 12): CoM position p and velocity v (world), Euler ZYX angles (roll, pitch, yaw), body
angular rate w. Forces (..., 4, 3) are world-frame ground reaction forces at the four feet, leg order
FL, FR, RL, RR; contact flags (..., 4) switch them on or off; foot positions (4, 3) or (..., 4, 3), world.

    p' = v
    v' = (1/m) sum_i c_i f_i + g
    Theta' = E'^-1(Theta) w
    w' = I^-1 (R^T sum_i c_i (r_i - p) x f_i - w x I w)

Every leading dimension is a batch dimension (samples); nothing loops over them. One explicit-Euler
step, written once as scalar expressions of component tensors (``_euler_step``), serves both ``step``
((..., 12) states) and ``rollout`` (samples last, which torch.compile fuses into one loop).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import torch

from quadsbs.constants import GRAVITY


@dataclass(frozen=True)
class RigidBody:
    """Mass [kg] and body-frame inertia [kg m^2] as Python floats: constants on any device and dtype,
    which torch.compile bakes into the rollout kernel."""

    mass: float
    inertia: tuple[tuple[float, ...], ...]  # (3, 3)
    inertia_inverse: tuple[tuple[float, ...], ...]

    @classmethod
    def create(cls, mass: float, inertia) -> RigidBody:
        inertia = torch.as_tensor(inertia, dtype=torch.float64)
        return cls(mass=float(mass), inertia=tuple(map(tuple, inertia.tolist())),
                   inertia_inverse=tuple(map(tuple, torch.linalg.inv(inertia).tolist())))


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


def contact_wrench(forces: torch.Tensor, contact: torch.Tensor,
                   feet: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Total force and moment about the world origin, (..., 3) each, of the active foot forces."""
    active = forces * contact.unsqueeze(-1)
    return active.sum(dim=-2), torch.linalg.cross(feet.expand_as(active), active, dim=-1).sum(dim=-2)


def _to_body(cos, sin, x, y, z):
    """R^T (x, y, z) for R = R_z(yaw) R_y(pitch) R_x(roll), given (cos, sin) of (roll, pitch, yaw)."""
    (cr, cp, cy), (sr, sp, sy) = cos, sin
    x, y = cy * x + sy * y, cy * y - sy * x  # undo yaw
    x, z = cp * x - sp * z, sp * x + cp * z  # undo pitch
    y, z = cr * y + sr * z, cr * z - sr * y  # undo roll
    return x, y, z


def world_to_body(euler: torch.Tensor, vector: torch.Tensor) -> torch.Tensor:
    """R^T v for (..., 3) Euler angles and vectors: three planar rotations, no 3 x 3 matrices."""
    return torch.stack(_to_body(torch.cos(euler).unbind(-1), torch.sin(euler).unbind(-1), *vector.unbind(-1)),
                       dim=-1)


def _euler_step(body: RigidBody, state, force, moment, dt: float, external=None):
    """Eq. (1), one explicit-Euler step on components: ``state`` 12 tensors (p, v, Theta, w), ``force`` and
    ``moment`` (about the world origin) 3 each, all broadcastable; ``external`` (force at the CoM, torque
    about it), 3 world components each, or None; returns the 12 next components."""
    px, py, pz, vx, vy, vz, roll, pitch, yaw, wx, wy, wz = state
    fx, fy, fz = force
    mx, my, mz = moment
    # Torque of the foot forces about the CoM (world).
    cx, cy, cz = mx - (py * fz - pz * fy), my - (pz * fx - px * fz), mz - (px * fy - py * fx)
    if external is not None:
        (efx, efy, efz), (etx, ety, etz) = external
        fx, fy, fz = fx + efx, fy + efy, fz + efz
        cx, cy, cz = cx + etx, cy + ety, cz + etz
    (i00, i01, i02), (i10, i11, i12), (i20, i21, i22) = body.inertia
    (j00, j01, j02), (j10, j11, j12), (j20, j21, j22) = body.inertia_inverse
    m = body.mass
    cos = (torch.cos(roll), torch.cos(pitch), torch.cos(yaw))
    sin = (torch.sin(roll), torch.sin(pitch), torch.sin(yaw))
    tx, ty, tz = _to_body(cos, sin, cx, cy, cz)  # in the body frame
    hx, hy, hz = i00 * wx + i01 * wy + i02 * wz, i10 * wx + i11 * wy + i12 * wz, i20 * wx + i21 * wy + i22 * wz
    ux, uy, uz = tx - (wy * hz - wz * hy), ty - (wz * hx - wx * hz), tz - (wx * hy - wy * hx)  # tau - w x I w
    (cr, cp, _), (sr, sp, _) = cos, sin
    lever = (sr * wy + cr * wz) / cp  # Theta' = E'^-1 w shares this term
    return (px + dt * vx, py + dt * vy, pz + dt * vz,
            vx + (dt / m) * fx, vy + (dt / m) * fy, vz + dt * (fz / m - GRAVITY),
            roll + dt * (wx + lever * sp), pitch + dt * (cr * wy - sr * wz), yaw + dt * lever,
            wx + dt * (j00 * ux + j01 * uy + j02 * uz), wy + dt * (j10 * ux + j11 * uy + j12 * uz),
            wz + dt * (j20 * ux + j21 * uy + j22 * uz))


def _external(wrench: torch.Tensor | None):
    return None if wrench is None else (wrench[:3].unbind(0), wrench[3:].unbind(0))


def step(body: RigidBody, state: torch.Tensor, forces: torch.Tensor, contact: torch.Tensor,
         feet: torch.Tensor, dt: float, wrench: torch.Tensor | None = None) -> torch.Tensor:
    """One explicit-Euler step (the reference implementation's integrator) of (..., 12) states under
    (..., 4, 3) forces, (..., 4) contact flags, (4, 3) foot positions and an optional external ``wrench``
    (6,): world force at the CoM and torque about it."""
    force, moment = contact_wrench(forces, contact, feet)
    return torch.stack(_euler_step(body, state.unbind(-1), force.unbind(-1), moment.unbind(-1), dt,
                                   _external(wrench)), dim=-1)


def rollout_steps(body: RigidBody, state: torch.Tensor, forces: torch.Tensor, feet: torch.Tensor, dt: float,
                  wrench: torch.Tensor | None = None) -> Iterator[tuple[torch.Tensor, ...]]:
    """The 12 state components, each (K,), after each of N steps of ``step``'s integrator.

    Samples are the last dimension throughout, so every operation runs over contiguous K-vectors:
    ``state`` (12,) or (12, K), ``forces`` (N, 4, 3, K) world-frame foot forces already zero in swing,
    ``feet`` (4, 3), fixed over the horizon; ``wrench`` (6,) an external wrench held over the horizon
    (world force at the CoM, torque about it) or None; torch.compile turns the steps into one loop over
    samples with the horizon unrolled inside.
    """
    total = forces.sum(dim=1)  # (N, 3, K)
    moment = torch.linalg.cross(feet[None, :, :, None], forces, dim=2).sum(dim=1)  # about the world origin
    components = state.reshape(12, -1).expand(12, forces.shape[-1]).unbind(0)
    external = _external(wrench)
    for n in range(forces.shape[0]):
        components = _euler_step(body, components, total[n].unbind(0), moment[n].unbind(0), dt, external)
        yield components


def rollout(body: RigidBody, state: torch.Tensor, forces: torch.Tensor, feet: torch.Tensor, dt: float,
            wrench: torch.Tensor | None = None) -> torch.Tensor:
    """States (N, 12, K) after each of N steps of :func:`rollout_steps`."""
    return torch.stack([torch.stack(components)
                        for components in rollout_steps(body, state, forces, feet, dt, wrench)])
