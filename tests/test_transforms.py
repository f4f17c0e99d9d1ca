"""Feature transforms: tile coding by hand, RBF values, GymEnv specs, the shared histogram RBF."""

from __future__ import annotations

import doctest

import numpy as np
import pytest
import torch
from torchrl.envs import GymEnv, TransformedEnv
from torchrl.envs.utils import check_env_specs

import torch_homing.transforms
from torch_homing.transforms import GaussianRBF, HistogramRBFTransform, TileCoding


def test_docstring_examples_run():
    result = doctest.testmod(torch_homing.transforms)
    assert result.attempted > 0 and result.failed == 0


# -- tile coding ---------------------------------------------------------------------------------


def test_tile_coding_by_hand_in_one_dimension():
    # [0, 4] in 4 tiles of width 1, 2 tilings: the second is shifted by 1/2 tile (offset 1·1/2)
    tc = TileCoding(low=[0.0], high=[4.0], n_tilings=2, tiles=4)
    assert tc.n_features == 2 * 5
    # x = 1.2: tiling 0 → tile 1; tiling 1 (grid at -0.5, 0.5, 1.5, ...) → tile 1 (0.5..1.5)
    # x = 1.7: tiling 0 → tile 1; tiling 1 → tile 2 (1.5..2.5); the bounds clip to the last tile
    idx = tc.active_tiles(torch.tensor([[1.2], [1.7], [0.0], [4.0], [9.0]]))
    assert idx.tolist() == [[1, 5 + 1], [1, 5 + 2], [0, 5 + 0], [3, 5 + 4], [3, 5 + 4]]


def test_tile_coding_asymmetric_offsets_in_two_dimensions():
    # 4 tilings: tiling t is displaced by t·(1, 3)/4 of a tile (mod one tile), S&B §9.5.4
    tc = TileCoding(low=[0.0, 0.0], high=[2.0, 2.0], n_tilings=4, tiles=2)
    assert tc.offsets.tolist() == [[0, 0], [1, 3], [2, 2], [3, 1]]
    # a point just below (1, 1): q = floor(0.99·4) = 3 in quarter tiles in each dim
    idx = tc.active_tiles(torch.tensor([0.99, 0.99]))
    coords = [
        ((3 + 0) // 4, (3 + 0) // 4),
        ((3 + 1) // 4, (3 + 3) // 4),
        ((3 + 2) // 4, (3 + 2) // 4),
        ((3 + 3) // 4, (3 + 1) // 4),
    ]
    assert idx.tolist() == [t * 9 + 3 * i + j for t, (i, j) in enumerate(coords)]


def test_tile_coding_features_are_binary_and_generalize_locally():
    tc = TileCoding(low=[-1.2, -0.07], high=[0.6, 0.07], n_tilings=8, tiles=8)
    x = torch.tensor([[-0.5, 0.01], [-0.49, 0.01], [0.4, -0.06]])
    phi = tc.features(x)
    assert phi.dtype == torch.float32 and set(phi.unique().tolist()) == {0.0, 1.0}
    assert phi.sum(-1).tolist() == [8.0, 8.0, 8.0]
    shared = (phi[0] * phi[1]).sum()
    assert 0 < shared < 8 and (phi[0] * phi[2]).sum() == 0  # near: some tiles; far: none
    # batched over extra leading dims, and the same rows as one at a time
    batched = tc.features(x.reshape(3, 1, 2))
    assert torch.equal(batched.reshape(3, -1), phi)


def test_bad_tile_coding_inputs_are_clear_errors():
    with pytest.raises(ValueError, match="unbounded observation space needs explicit low/high"):
        TileCoding(low=[-np.inf, 0.0], high=[np.inf, 1.0])
    with pytest.raises(ValueError, match="required"):
        TileCoding(low=None, high=[1.0])
    with pytest.raises(ValueError, match="tiles has 3 entries, the observation has 2"):
        TileCoding(low=[0, 0], high=[1, 1], tiles=[2, 2, 2])
    with pytest.raises(ValueError, match="high must exceed"):
        TileCoding(low=[0.0], high=[0.0])
    with pytest.raises(ValueError, match="expected observations with 2 dims"):
        TileCoding(low=[0, 0], high=[1, 1]).features(torch.zeros(3))


# -- Gaussian RBF --------------------------------------------------------------------------------


def _dense_by_torch(tc: TileCoding, obs: torch.Tensor) -> torch.Tensor:
    """The torch path (what CUDA runs, and what the CPU ran before the numpy path)."""
    idx = tc._active_torch(obs)
    return torch.zeros(*idx.shape[:-1], tc.n_features).scatter_(-1, idx, 1.0)


@pytest.mark.parametrize(
    ("low", "high", "n", "tiles"),
    [
        ([-1.2, -0.07], [0.6, 0.07], 8, 8),  # MountainCar
        (
            [-1.0] * 4 + [-4 * np.pi, -9 * np.pi],
            [1.0] * 4 + [4 * np.pi, 9 * np.pi],
            16,
            [2, 2, 2, 2, 3, 3],
        ),  # Acrobot
        ([0.0, -1.0, 2.0], [1.0, 2.0, 3.0], 4, [3, 1, 5]),
    ],
)
def test_tile_coding_numpy_path_is_the_torch_path_bit_for_bit(low, high, n, tiles):
    """Batches of runs (and leading dims), values beyond the bounds and exactly on tile edges."""
    tc = TileCoding(low, high, n_tilings=n, tiles=tiles)
    lo, hi = torch.tensor(low), torch.tensor(high)
    gen = torch.Generator().manual_seed(0)
    spread = torch.rand(4096, len(low), generator=gen) * 1.4 - 0.2
    per_dim = torch.tensor(tiles if isinstance(tiles, list) else [tiles] * len(low))
    edges = torch.randint(0, 2 * n * int(per_dim.max()), (1024, len(low)), generator=gen)
    for obs in (
        lo + (hi - lo) * spread,
        (lo + (hi - lo) * edges / (per_dim * n)).float(),
        (lo + (hi - lo) * spread).double(),
        (lo + (hi - lo) * spread).reshape(64, 64, -1),
        lo + (hi - lo) * spread[0],
    ):
        assert torch.equal(tc.active_tiles(obs), tc._active_torch(obs))
        assert torch.equal(tc.features(obs), _dense_by_torch(tc, obs))
    with pytest.raises(ValueError, match="non-finite observation"):
        tc.features(torch.full((2, len(low)), float("nan")))


def test_gaussian_rbf_values():
    rbf = GaussianRBF(low=[0.0, -1.0], high=[2.0, 1.0], centers=[2, 3], sigma=0.5)
    assert rbf.n_features == 6
    # x = (2, 0) → unit box (1, 0.5); centres (0|1) × (0|0.5|1), last dim fastest
    phi = rbf.features(torch.tensor([2.0, 0.0], dtype=torch.float64))
    d2 = torch.tensor([1 + 0.25, 1, 1 + 0.25, 0.25, 0, 0.25], dtype=torch.float64)
    torch.testing.assert_close(phi, torch.exp(-d2 / (2 * 0.25)).float())
    with pytest.raises(ValueError, match="sigma must be > 0"):
        GaussianRBF(low=[0.0], high=[1.0], sigma=0.0)


# -- on TorchRL envs -----------------------------------------------------------------------------


def test_transforms_pass_check_env_specs_on_gymenv():
    env = GymEnv("MountainCar-v0")
    space = env.observation_spec["observation"].space
    tiled = TransformedEnv(env, TileCoding(space.low, space.high, n_tilings=4, tiles=5))
    check_env_specs(tiled)
    td = tiled.rollout(5)
    assert td["next", "features"].shape == (5, 4 * 36)
    assert (td["next", "features"].sum(-1) == 4).all() and (td["features"].sum(-1) == 4).all()
    bounds = ([-2.4, -3.0, -0.21, -3.5], [2.4, 3.0, 0.21, 3.5])
    rbf = TransformedEnv(GymEnv("CartPole-v1"), GaussianRBF(*bounds, centers=3))
    check_env_specs(rbf)
    assert rbf.rollout(3)["next", "features"].shape == (3, 81)


def test_histogram_rbf_transform_is_the_homing_envs_features():
    """The transform on the homing env's raw camera image gives the env's own features."""
    from torch_homing.envs.torchrl_env import make_torchrl_env

    env = make_torchrl_env(camera_width=32, camera_height=24, read_info=False)
    views = env._env.unwrapped.stored_views
    t = HistogramRBFTransform(views, bin_size=3, in_keys=["image"], out_keys=["phi"])
    tenv = TransformedEnv(env, t)
    try:
        check_env_specs(tenv)
        td = tenv.rollout(4)
        assert td["next", "phi"].shape == (4, 774)
        torch.testing.assert_close(td["next", "phi"], td["next", "features"], rtol=0, atol=1e-6)
        torch.testing.assert_close(td["phi"], td["features"], rtol=0, atol=1e-6)
        assert t.nrb(td["next", "phi"]).shape == (4,)
    finally:
        tenv.close()


def test_histogram_rbf_transform_updates_sigma2_when_episodes_end():
    views = torch.randint(0, 256, (2, 6, 8, 3), dtype=torch.uint8)
    t = HistogramRBFTransform(views)
    before = float(t.rbf.sigma2)
    t._apply_transform(torch.randint(0, 256, (3, 6, 8, 3), dtype=torch.uint8))
    from tensordict import TensorDict

    reset = TensorDict({"pixels": torch.randint(0, 256, (3, 6, 8, 3), dtype=torch.uint8)}, [3])
    t._reset(TensorDict({"_reset": torch.tensor([True, False, True])}, [3]), reset)
    assert int(t.rbf.episodes) == 2 and float(t.rbf.sigma2) != before
    assert reset["features"].shape == (3, 2 * 3 * 86)
    with pytest.raises(ValueError, match="uint8"):
        t.features(torch.zeros(6, 8, 3))
