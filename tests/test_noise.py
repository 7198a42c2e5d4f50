import numpy as np
import pytest
import torch

from quadsbs.mpc.sampling.noise import NoiseSource, NoiseStream


def test_uniform_and_normal_have_the_right_moments_and_shape():
    stream = NoiseStream(NoiseSource(0, torch.device("cpu")).next_key())
    u = stream.uniform((200_000,), torch.float64)
    assert 0 < u.min() and u.max() < 1
    assert abs(u.mean().item() - 0.5) < 3e-3 and abs(u.var().item() - 1 / 12) < 2e-3
    counts = torch.histc(u, bins=20, min=0, max=1)  # chi-square against uniform, 19 dof: p=0.001 at 43.8
    assert ((counts - 10_000) ** 2 / 10_000).sum() < 43.8
    z = stream.normal((1001, 3), torch.float64)
    assert z.shape == (1001, 3)
    z = stream.normal((200_000,), torch.float64)
    assert abs(z.mean().item()) < 0.01 and abs(z.std().item() - 1) < 0.01
    assert abs((z.abs() < 1.959964).double().mean().item() - 0.95) < 3e-3


def test_draws_are_reproducible_and_distinct():
    a, b = NoiseSource(1, torch.device("cpu")), NoiseSource(1, torch.device("cpu"))
    first = [NoiseStream(a.next_key()).normal((1000,), torch.float64) for _ in range(3)]
    again = [NoiseStream(b.next_key()).normal((1000,), torch.float64) for _ in range(3)]
    for x, y in zip(first, again, strict=True):
        torch.testing.assert_close(x, y, rtol=0, atol=0)
    other = NoiseStream(NoiseSource(2, torch.device("cpu")).next_key()).normal((1000,), torch.float64)
    for x, y in ((first[0], first[1]), (first[1], first[2]), (first[0], other)):
        assert abs(np.corrcoef(x.numpy(), y.numpy())[0, 1]) < 0.1  # |r| < 0.1 at n = 1000: no correlation
    stream = NoiseStream(a.next_key())
    x, y = stream.normal((1000,), torch.float64), stream.normal((1000,), torch.float64)  # two streams of one draw
    assert abs(np.corrcoef(x.numpy(), y.numpy())[0, 1]) < 0.1
    a.reset()
    torch.testing.assert_close(NoiseStream(a.next_key()).normal((1000,), torch.float64), first[0], rtol=0, atol=0)


def test_each_draws_key_is_the_hash_of_its_count_and_the_seed_as_the_tensor_hash_gives_it():
    from quadsbs.mpc.sampling.noise import mix

    source = NoiseSource(7, torch.device("cpu"))
    seed_key = mix(torch.tensor(7, dtype=torch.int64))
    for draw in range(5):
        key = source.next_key()
        assert key.dtype == torch.int64 and key.shape == ()
        assert torch.equal(key, mix(torch.tensor(draw, dtype=torch.int64) ^ seed_key))


@pytest.mark.slow
def test_int32_bits_are_the_32_bit_hash_eager_and_compiled():
    """The per-sample int32 hash gives the bits of the reference hash, for patterns above 2^31 too."""
    from quadsbs.mpc.sampling.noise import as_int32, mix, mix32

    values = torch.cat([torch.arange(70_000, dtype=torch.int64), torch.tensor([2**31 - 1, 2**31, 2**32 - 1]),
                        torch.randint(0, 2**32, (70_000,), generator=torch.Generator().manual_seed(0))])
    reference = mix(values)
    patterns = as_int32(values)
    for hash32 in (mix32, torch.compile(mix32, dynamic=False)):
        assert torch.equal(hash32(patterns).to(torch.int64) & 0xFFFFFFFF, reference)
