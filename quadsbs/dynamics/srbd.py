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
((..., 12) states) and ``rollout_steps`` (component tensors over the samples, which torch.compile fuses
into one loop).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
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


def contact_wrench(forces: torch.Tensor, contact: torch.Tensor | None, feet: torch.Tensor,
                   legs_dim: int = -2) -> tuple[torch.Tensor, torch.Tensor]:
    """Total force and moment about the world origin of the active foot forces (..., 4, 3) under
    ``contact`` (..., 4): (..., 3) each. Samples last, (N, 4, 3, K) forces already zero in swing: ``contact``
    None, ``legs_dim`` 1 and ``feet`` (4, 3, 1), giving (N, 3, K)."""
    active = forces if contact is None else forces * contact.unsqueeze(-1)
    return active.sum(dim=legs_dim), torch.linalg.cross(feet.expand_as(active), active, dim=legs_dim + 1).sum(
        dim=legs_dim)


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


LegForces = list[tuple[torch.Tensor, torch.Tensor, torch.Tensor]]  # (x, y, z) world force of each leg
Wrench = tuple[list, list]  # (force x, y, z; moment about the world origin x, y, z), component tensors


def leg_wrenches(step_forces: Iterable[LegForces], feet: torch.Tensor) -> Iterator[Wrench]:
    """Per step the total force and moment about the world origin of the four legs' forces, summed leg by
    leg on components (what torch.compile fuses into the rollout loop); ``feet`` (4, 3), world."""
    feet_components = [leg.unbind(0) for leg in feet.unbind(0)]
    for legs in step_forces:
        force, moment = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
        for (rx, ry, rz), (x, y, z) in zip(feet_components, legs, strict=True):
            force = [force[0] + x, force[1] + y, force[2] + z]
            moment = [moment[0] + (ry * z - rz * y), moment[1] + (rz * x - rx * z), moment[2] + (rx * y - ry * x)]
        yield force, moment


def stacked_wrenches(forces: torch.Tensor, feet: torch.Tensor) -> Iterator[Wrench]:
    """:func:`leg_wrenches` of (N, 4, 3, K) forces: :func:`contact_wrench` over the whole horizon at once
    (the eager path's arrangement: the same sums in two operations)."""
    force, moment = contact_wrench(forces, None, feet[:, :, None], legs_dim=1)  # (N, 3, K) each
    for step_force, step_moment in zip(force, moment, strict=True):
        yield list(step_force.unbind(0)), list(step_moment.unbind(0))


def rollout_steps(body: RigidBody, state: torch.Tensor, step_wrenches: Iterable[Wrench], dt: float,
                  wrench: torch.Tensor | None = None) -> Iterator[tuple[torch.Tensor, ...]]:
    """The 12 state components, each (K,), after each step of ``step``'s integrator.

    Everything is a component tensor over the samples (K,) (or a scalar that broadcasts): ``state`` (12,)
    or (12, K); ``step_wrenches`` per step the feet's total force and moment about the world origin
    (:func:`leg_wrenches` or :func:`stacked_wrenches`); ``wrench`` (6,) an external wrench held over the
    horizon (world force at the CoM, torque about it) or None. With every operation over the same K
    samples, torch.compile makes the whole rollout one loop over samples with the horizon unrolled
    inside: no force or state is ever written to memory.
    """
    components = state.reshape(12, -1).unbind(0)
    external = _external(wrench)
    for force, moment in step_wrenches:
        components = _euler_step(body, components, force, moment, dt, external)
        yield components


def leg_forces(forces: torch.Tensor) -> Iterator[LegForces]:
    """Per step the legs' force components of (N, 4, 3, K) forces, as ``leg_wrenches`` takes them."""
    for step in forces.unbind(0):
        yield [tuple(leg.unbind(0)) for leg in step.unbind(0)]


def rollout(body: RigidBody, state: torch.Tensor, forces: torch.Tensor, feet: torch.Tensor, dt: float,
            wrench: torch.Tensor | None = None) -> torch.Tensor:
    """States (N, 12, K) after each of N steps of :func:`rollout_steps` under (N, 4, 3, K) forces."""
    return torch.stack([torch.stack(torch.broadcast_tensors(*components))
                        for components in rollout_steps(body, state, stacked_wrenches(forces, feet), dt, wrench)])
