import math

import numpy as np
import pytest
import torch

from quadsbs.dynamics.srbd import RigidBody, rotation_matrix, step, world_to_body

INERTIA = np.array([[0.23, -0.001, -0.016], [-0.001, 0.9, 0.0], [-0.016, 0.0, 0.92]])
FEET = torch.tensor([[0.24, 0.13, 0.0], [0.24, -0.13, 0.0], [-0.24, 0.13, 0.0], [-0.24, -0.13, 0.0]],
                    dtype=torch.float64)


def body():
    return RigidBody.create(24.6, INERTIA)


def random_states(k, seed=0):
    g = torch.Generator().manual_seed(seed)
    state = torch.randn(k, 12, generator=g, dtype=torch.float64) * 0.2
    state[:, 2] += 0.33
    return state


def test_batched_step_equals_single_sample_steps():
    states = random_states(64)
    g = torch.Generator().manual_seed(1)
    forces = torch.randn(64, 4, 3, generator=g, dtype=torch.float64) * 20 + torch.tensor([0, 0, 60.0])
    contact = torch.rand(64, 4, generator=g) > 0.3
    batched = step(body(), states, forces, contact.double(), FEET, 0.02)
    for i in range(64):
        single = step(body(), states[i], forces[i], contact[i].double(), FEET, 0.02)
        torch.testing.assert_close(batched[i], single, rtol=1e-12, atol=1e-12)


def test_free_fall_matches_the_analytic_answer():
    state = torch.zeros(12, dtype=torch.float64)
    state[2], state[3], state[5] = 1.0, 0.3, 0.5
    dt, n = 1e-4, 5000
    for _ in range(n):
        state = step(body(), state, torch.full((4, 3), 50.0, dtype=torch.float64), torch.zeros(4, dtype=torch.float64),
                     FEET, dt)
    t = dt * n
    assert state[0].item() == pytest.approx(0.3 * t, abs=1e-9)
    assert state[5].item() == pytest.approx(0.5 - 9.81 * t, abs=1e-9)
    assert state[2].item() == pytest.approx(1.0 + 0.5 * t - 0.5 * 9.81 * t * t, abs=1e-3)  # Euler: O(dt) error


def test_free_body_keeps_its_world_angular_momentum():
    """Without contact the gyroscopic term must conserve R I w (torque-free rigid body)."""
    b = body()
    state = torch.zeros(12, dtype=torch.float64)
    state[2] = 1.0
    state[6:9] = torch.tensor([0.1, -0.2, 0.3])
    state[9:12] = torch.tensor([2.0, 0.5, -1.0])

    def momentum(x):
        return rotation_matrix(x[6:9]) @ (torch.tensor(b.inertia, dtype=torch.float64) @ x[9:12])

    start = momentum(state)
    for _ in range(2000):
        state = step(b, state, torch.zeros(4, 3, dtype=torch.float64), torch.zeros(4, dtype=torch.float64), FEET,
                     1e-5)
    torch.testing.assert_close(momentum(state), start, rtol=0, atol=2e-3 * start.norm().item())


def test_world_to_body_is_the_transposed_rotation():
    g = torch.Generator().manual_seed(3)
    euler = torch.randn(20, 3, generator=g, dtype=torch.float64)
    vector = torch.randn(20, 3, generator=g, dtype=torch.float64)
    expected = (rotation_matrix(euler).transpose(-1, -2) @ vector.unsqueeze(-1)).squeeze(-1)
    torch.testing.assert_close(world_to_body(euler, vector), expected)


def test_torch_and_numpy_rotations_agree():
    from quadsbs.geometry import rotation_from_euler

    euler = torch.randn(10, 3, generator=torch.Generator().manual_seed(4), dtype=torch.float64)
    for e, r in zip(euler, rotation_matrix(euler), strict=True):
        np.testing.assert_allclose(r.numpy(), rotation_from_euler(e.numpy()), atol=1e-12)


def test_standing_forces_hold_the_body_still():
    b = body()
    state = random_states(1)[0] * 0
    state[2] = 0.33
    weight = torch.tensor([0.0, 0.0, 24.6 * 9.81 / 4], dtype=torch.float64).expand(4, 3)
    after = step(b, state, weight, torch.ones(4, dtype=torch.float64), FEET, 0.02)
    torch.testing.assert_close(after, state, atol=1e-12, rtol=0)
    assert math.isfinite(after.sum().item())


@pytest.mark.parametrize("with_wrench", [False, True])
def test_horizon_rollout_equals_repeated_steps(with_wrench):
    """The samples-last horizon loop (one call for all samples and steps) equals stepping each sample alone,
    with and without an external wrench."""
    from quadsbs.dynamics.srbd import rollout

    wrench = torch.tensor([3.0, -20.0, 5.0, 4.0, -2.0, 1.0], dtype=torch.float64) if with_wrench else None
    b, k, n, dt = body(), 5, 12, 0.02
    g = torch.Generator().manual_seed(7)
    x0 = random_states(1, seed=3)[0]
    contact = (torch.rand(n, 4, generator=g) > 0.4).double()
    forces = torch.randn(n, 4, 3, k, generator=g, dtype=torch.float64) * 20 + torch.tensor([0, 0, 60.0])[:, None]
    forces = forces * contact[:, :, None, None]
    states = rollout(b, x0, forces, FEET, dt, wrench)
    assert states.shape == (n, 12, k)
    for i in range(k):
        x = x0
        for j in range(n):
            x = step(b, x, forces[j, :, :, i], contact[j], FEET, dt, wrench)
            torch.testing.assert_close(states[j, :, i], x, rtol=1e-12, atol=1e-12)


def test_an_external_wrench_changes_the_momenta_by_its_impulse():
    """No foot forces: the linear momentum changes by (f + m g) dt, the body angular momentum by tau dt."""
    b, dt = body(), 0.01
    state = torch.zeros(12, dtype=torch.float64)
    state[2] = 0.4
    wrench = torch.tensor([6.0, -12.0, 30.0, 1.5, -0.5, 0.8], dtype=torch.float64)
    after = step(b, state, torch.zeros(4, 3, dtype=torch.float64), torch.ones(4, dtype=torch.float64), FEET, dt, wrench)
    expected_velocity = dt * (wrench[:3] / b.mass - torch.tensor([0.0, 0.0, 9.81], dtype=torch.float64))
    torch.testing.assert_close(after[3:6], expected_velocity, rtol=1e-12, atol=1e-12)
    # At rest and level, I w' = tau: the body angular momentum changes by the torque impulse.
    torch.testing.assert_close(torch.as_tensor(INERTIA) @ after[9:12], dt * wrench[3:], rtol=1e-12, atol=1e-12)
    without = step(b, state, torch.zeros(4, 3, dtype=torch.float64), torch.ones(4, dtype=torch.float64), FEET, dt)
    torch.testing.assert_close(without[9:12], torch.zeros(3, dtype=torch.float64))
