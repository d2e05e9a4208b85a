import torch

from swarm_marl.core.rng import BatchRandom


def test_uniform_in_open_interval_with_right_moments():
    rng = BatchRandom(4)
    rng.seed(123)
    u = rng.uniform((50_000,))
    assert u.shape == (4, 50_000)
    assert (u > 0).all() and (u < 1).all()
    assert abs(u.mean().item() - 0.5) < 0.005
    assert abs(u.var().item() - 1 / 12) < 0.002


def test_normal_moments_and_no_correlation_between_envs():
    rng = BatchRandom(2)
    rng.seed(7)
    z = rng.normal((100_000,))
    assert abs(z.mean().item()) < 0.02
    assert abs(z.std().item() - 1) < 0.02
    corr = torch.corrcoef(z)[0, 1].item()
    assert abs(corr) < 0.02
    # both Box-Muller outputs are used: the cosine and sine halves are uncorrelated too
    assert abs(torch.corrcoef(z[0].view(2, -1))[0, 1].item()) < 0.02
    odd = rng.normal((5, 3))  # an odd count drops the last sine
    assert odd.shape == (2, 5, 3) and torch.isfinite(odd).all()


def test_same_seed_same_numbers_and_streams_do_not_depend_on_batch_size():
    small, large = BatchRandom(1), BatchRandom(8)
    small.seed(99)
    large.seed(99)
    assert torch.equal(small.uniform((10,))[0], large.uniform((10,))[0])
    # env 3 of the large batch, drawn alone, gives what it gives inside the batch
    alone = BatchRandom(8)
    alone.seed(99)
    only_three = alone.uniform((10,), torch.tensor([3]))
    again = BatchRandom(8)
    again.seed(99)
    assert torch.equal(only_three[0], again.uniform((10,))[3])


def test_consecutive_draws_and_envs_differ():
    rng = BatchRandom(3)
    rng.seed(5)
    first, second = rng.uniform((16,)), rng.uniform((16,))
    assert not torch.equal(first, second)
    assert not torch.equal(first[0], first[1])


def test_partial_reseed_touches_only_chosen_envs():
    rng = BatchRandom(3)
    rng.seed(1)
    rng.uniform((4,))
    before = rng.get_state()
    rng.seed(2, torch.tensor([1]))
    after = rng.get_state()
    assert torch.equal(before["keys"][[0, 2]], after["keys"][[0, 2]])
    assert not torch.equal(before["keys"][1], after["keys"][1])
    assert after["counters"][1] == 0 and after["counters"][0] == 1


def test_addressed_draws_do_not_depend_on_which_elements_are_drawn():
    rng = BatchRandom(2)
    rng.seed(3)
    envs = torch.tensor([0, 1, 1])
    elements = torch.tensor([5, 5, 9])
    all_three = rng.uniform_at(envs, elements)
    just_last = rng.uniform_at(envs[2:], elements[2:])
    assert torch.equal(all_three[2:], just_last)
    assert all_three[0] != all_three[1]


def test_salt_separates_consumers():
    a, b = BatchRandom(1, salt=1), BatchRandom(1, salt=2)
    a.seed(0)
    b.seed(0)
    assert not torch.equal(a.uniform((8,)), b.uniform((8,)))


def test_python_and_tensor_mixers_agree():
    from swarm_marl.core.rng import mix32, mix32_int

    values = [0, 1, 2**31, 2**32 - 1, 123456789, 2**40 + 17]
    tensor = mix32(torch.tensor(values, dtype=torch.int64)).tolist()
    assert tensor == [mix32_int(v) for v in values]


def test_check_seed_accepts_every_integral_type_in_range():
    import numpy as np

    from swarm_marl.core.rng import check_seed

    for seed in (3, np.int64(3), np.uint8(3), np.array(3), torch.tensor(3)):
        value = check_seed(seed)
        assert value == 3 and type(value) is int
    assert check_seed(2**64 - 1) == 2**64 - 1
    assert check_seed(np.uint64(2**64 - 1)) == 2**64 - 1


def test_check_seed_rejects_without_wrapping():
    import numpy as np
    import pytest

    from swarm_marl.core.rng import check_seed, check_seeds

    for seed in (-1, 2**64, 2**64 + 3, np.int64(-5)):
        with pytest.raises(ValueError, match=r"seed must lie in \[0, 2\*\*64\)"):
            check_seed(seed)
    for seed in (True, np.True_, torch.tensor(True), 1.0, "3", None, torch.tensor([3])):
        with pytest.raises(TypeError, match="seed must be an integer"):
            check_seed(seed)
    with pytest.raises(ValueError, match=r"env_seed\[1\] must lie"):
        check_seeds([1, -1], "env_seed")
    assert check_seeds(np.array([1, 2])) == [1, 2]


def test_streams_reject_out_of_range_seeds_and_use_all_64_bits():
    import pytest

    rng = BatchRandom(2)
    with pytest.raises(ValueError, match="seed must lie"):
        rng.seed(2**64 + 3)  # used to alias seed 3
    with pytest.raises(ValueError, match=r"seed\[0\] must lie"):
        rng.seed([-1, 0])
    a, b = BatchRandom(1), BatchRandom(1)
    a.seed(3)
    b.seed(3 + 2**32)
    assert not torch.equal(a.uniform((8,)), b.uniform((8,)))
