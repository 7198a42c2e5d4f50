"""Sampling MPC (the paper's sections III-IV): K force-spline samples rolled out through the batched
single-rigid-body model, scored by a quadratic tracking cost, and the sampling distribution updated
once per tick, warm-started from the previous tick's solution shifted by one control period.

Parameters of one sample: P knot values per force component and leg, (4, 3, P) flattened. Forces over
the horizon are the natural cubic spline through the knots, plus m g / n_stance on the vertical of
each stance leg; swing legs push nothing; then each force is made feasible (friction cone and normal
force bounds).
"""

from __future__ import annotations

import numpy as np
import torch

from quadsbs.config import ControllerConfig
from quadsbs.dynamics.srbd import RigidBody, derivative_from_wrench, wrench_map
from quadsbs.mpc.base import MPCProblem, MPCSolution, PredictiveController
from quadsbs.mpc.forces import clip_to_friction_box, knot_times, project_to_friction_cone, spline_matrix
from quadsbs.mpc.optimizers import OPTIMIZERS
from quadsbs.robots.description import GRAVITY


class SamplingMPC(PredictiveController):
    def __init__(self, cfg: ControllerConfig, mass: float, body_inertia: np.ndarray, device: str = "cpu",
                 dtype: str = "float32", seed: int = 0):
        super().__init__(mass)
        self.cfg = cfg
        self.device = torch.device(device)
        self.dtype = getattr(torch, dtype)
        self.body = RigidBody.create(mass, body_inertia, self.device, self.dtype)
        n, p = cfg.horizon, cfg.num_knots
        span = (0.0, (n - 1) * cfg.dt)
        steps = np.arange(n) * cfg.dt
        self.spline = self._tensor(spline_matrix(p, steps, span))  # (N, P)
        self.shift = self._tensor(spline_matrix(p, knot_times(p, n, cfg.dt) + 1.0 / cfg.frequency, span))
        w = cfg.weights
        self.state_weights = self._tensor(np.concatenate([w.position, w.velocity, w.orientation, w.angular_rate]))
        self.force_weights = self._tensor(w.force)
        self.optimizer = OPTIMIZERS[cfg.name](cfg, 4 * 3 * p, self.device, self.dtype)
        scale = torch.tensor([cfg.horizontal_scale, cfg.horizontal_scale, 1.0], device=self.device,
                             dtype=self.dtype)
        self.optimizer.scale = scale[None, :, None].expand(4, 3, p).reshape(-1).clone()
        self.generator = torch.Generator(device=self.device)
        self.generator.manual_seed(seed)
        self._feasible = project_to_friction_cone if cfg.friction_model == "cone" else clip_to_friction_box

    def _tensor(self, array) -> torch.Tensor:
        return torch.as_tensor(np.asarray(array, dtype=float), device=self.device, dtype=self.dtype)

    def reset(self) -> None:
        self.optimizer.reset()

    def forces(self, params: torch.Tensor, contact: torch.Tensor) -> torch.Tensor:
        """(K, N, 4, 3) feasible world-frame forces of (K, D) parameters; ``contact`` is (N, 4) or (K, N, 4)."""
        knots = params.reshape(-1, 4, 3, self.cfg.num_knots)
        forces = torch.einsum("np,klcp->knlc", self.spline, knots)
        stance = contact.to(self.dtype)
        share = self.mass * GRAVITY / stance.sum(dim=-1, keepdim=True).clamp_min(1.0)  # m g / n_stance
        forces = forces + torch.nn.functional.pad((share * stance).unsqueeze(-1), (2, 0))
        f_max = self.cfg.force_max_ratio * self.mass * GRAVITY
        forces = self._feasible(forces, self.cfg.friction_coefficient, self.cfg.force_min, f_max)
        return forces * stance.unsqueeze(-1)

    def rollout(self, params: torch.Tensor, x0: torch.Tensor, feet: torch.Tensor, contact: torch.Tensor,
                reference: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Costs (K,) and forces (K, N, 4, 3) of (K, D) parameters from state ``x0`` (12,).

        ``reference`` (N, 12) holds the desired state after each step. No loop runs over samples.
        """
        forces = self.forces(params, contact)
        wrench = forces.flatten(-2) @ wrench_map(feet)  # (K, N, 6): swing forces are already zero
        k_samples, dt, w = params.shape[0], self.cfg.dt, self.state_weights
        position, velocity, euler, rate = (part.expand(k_samples, 3) for part in x0.split(3))
        cost = torch.zeros(k_samples, device=self.device, dtype=self.dtype)
        for k in range(self.cfg.horizon):
            d_position, d_velocity, d_euler, d_rate = derivative_from_wrench(
                self.body, position, velocity, euler, rate, wrench[:, k, :3], wrench[:, k, 3:])
            position, velocity = position + dt * d_position, velocity + dt * d_velocity
            euler, rate = euler + dt * d_euler, rate + dt * d_rate
            ref = reference[k]
            euler_error = euler - ref[6:9]
            yaw_error = torch.remainder(euler_error[:, 2:] + torch.pi, 2 * torch.pi) - torch.pi  # yaw wraps
            euler_error = torch.cat([euler_error[:, :2], yaw_error], dim=1)
            cost = (cost + (position - ref[0:3]).square() @ w[0:3] + (velocity - ref[3:6]).square() @ w[3:6]
                    + euler_error.square() @ w[6:9] + (rate - ref[9:12]).square() @ w[9:12])
        cost = cost + (forces * forces).sum(dim=(1, 2)) @ self.force_weights
        # Knots of a leg in swing do not change the forces; without this term they would random-walk
        # and hand a wild warm start to the leg's next stance.
        cost = cost + self.cfg.knot_weight * (params * params).sum(dim=1)
        return cost, forces

    def reference_states(self, problem: MPCProblem) -> np.ndarray:
        """(N, 12) desired states after steps 1..N: constant velocity from the desired pose."""
        ref, n, dt = problem.reference, self.cfg.horizon, self.cfg.dt
        t = dt * np.arange(1, n + 1)
        x_ref = np.zeros((n, 12))
        x_ref[:, 0:2] = ref.position + t[:, None] * ref.velocity[:2]
        x_ref[:, 2] = ref.height
        x_ref[:, 3:6] = ref.velocity
        x_ref[:, 8] = ref.yaw + t * ref.yaw_rate
        x_ref[:, 11] = ref.yaw_rate  # body z rate equals the yaw rate when level
        return x_ref

    def _solve(self, problem: MPCProblem) -> MPCSolution:
        x0 = self._tensor(problem.state.as_vector())
        feet = self._tensor(problem.foot_positions)
        contact = torch.as_tensor(np.asarray(problem.contact_sequence[: self.cfg.horizon]), device=self.device)
        reference = self._tensor(self.reference_states(problem))
        self.optimizer.start_tick()
        for _ in range(self.cfg.iterations):
            samples = self.optimizer.sample(self.generator)
            costs, _ = self.rollout(samples, x0, feet, contact, reference)
            mean = self.optimizer.update(samples, costs)
        plan = self.forces(mean[None], contact)[0]
        # Warm start: the next tick's horizon starts one control period later.
        knots = self.optimizer.mean.reshape(4, 3, self.cfg.num_knots)
        self.optimizer.mean = (knots @ self.shift.T).reshape(-1)
        plan = plan.cpu().numpy().astype(float)  # the one host-device transfer of the tick
        return MPCSolution(forces=plan[0].copy(), solve_time=0.0, status="ok", force_plan=plan)
