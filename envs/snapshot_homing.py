"""Classical snapshot homing in the homing world: no learning, the env's own stored views.

Zeil, Hofmann & Chahl (2003) found that the pixel RMS difference between the current view and a
snapshot taken at home (the *image difference function*, IDF) grows smoothly with the distance
from the snapshot's place, so descending it homes. Here the robot has only the env's three
forward actions and its forward camera (58° wide), so it cannot turn in place to sample
headings: the descent is **run-and-tumble** (as bacteria climb a gradient): keep going straight
while the difference falls; when it rises, turn a random angle to a random side, then run again.
It uses only the current view and its own last difference, never the pose or a rendered
hypothetical view.

The difference is to the closest of the m stored views (the same snapshots the learner's
features compare with). A forward view's IDF mixes heading and place: it falls towards home
only while the robot faces the TV roughly as the snapshots do, which is what the catchment map
shows (docs/benchmark.md).
"""

from __future__ import annotations

import numpy as np

__all__ = ["image_difference", "RunAndTumble"]


def image_difference(image: np.ndarray, snapshots: np.ndarray) -> float:
    """RMS pixel difference (in [0, 1]) of an RGB ``image`` ``[H, W, 3]`` to the closest of the
    ``snapshots`` ``[m, H, W, 3]`` (uint8)."""
    d = image[None].astype(np.float32) - snapshots.astype(np.float32)
    return float(np.sqrt((d * d).mean(axis=(1, 2, 3))).min() / 255.0)


class RunAndTumble:
    """Image-difference descent by run-and-tumble (a catchment ``Policy``).

    Args:
        snapshots: the stored home views, uint8 ``[m, H, W, 3]`` (``env.stored_views``).
        tumble_steps: a tumble turns for a uniform number of steps in ``[low, high]``
            (4.3° each: 13°–90° with the default).
        tolerance: a rise of the difference smaller than this does not end a run.
        seed: the tumbles' random stream (reseeded at each ``reset`` with the episode count).

    Example:
        >>> import numpy as np
        >>> views = np.zeros((1, 4, 4, 3), np.uint8)
        >>> policy = RunAndTumble(views, seed=0)
        >>> policy.reset({"image": views[0]}, {})
        >>> policy({"image": views[0]}, {})  # no rise: keep running straight
        2
    """

    name = "image-difference run-and-tumble"
    uses_pose = False

    def __init__(
        self,
        snapshots: np.ndarray,
        tumble_steps: tuple[int, int] = (3, 21),
        tolerance: float = 0.0,
        seed: int = 0,
    ) -> None:
        low, high = (int(v) for v in tumble_steps)
        if not 1 <= low <= high:
            raise ValueError(f"tumble_steps must be 1 <= low <= high, got {tumble_steps}")
        self.snapshots = np.asarray(snapshots, dtype=np.uint8)
        self.tumble_steps, self.tolerance, self.seed = (low, high), float(tolerance), int(seed)
        self._episodes = 0
        self.reset({"image": self.snapshots[0]}, {})
        self._episodes = 0

    def reset(self, obs: dict, info: dict) -> None:
        self.rng = np.random.default_rng([self.seed, self._episodes])
        self._episodes += 1
        self.previous = image_difference(obs["image"], self.snapshots)
        self.turning, self.turn = 0, 0

    def __call__(self, obs: dict, info: dict) -> int:
        d = image_difference(obs["image"], self.snapshots)
        rose = d > self.previous + self.tolerance
        self.previous = d
        if self.turning > 0:  # finish the tumble
            self.turning -= 1
            return self.turn
        if not rose:
            return 2  # run: Go_Forward
        self.turn = int(self.rng.integers(2))  # tumble: Left_Forward or Right_Forward
        self.turning = int(self.rng.integers(self.tumble_steps[0], self.tumble_steps[1] + 1)) - 1
        return self.turn
