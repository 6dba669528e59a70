"""Input featurisation: the environment's observation as the networks see it.

The observation (``env/observations.py``) gives every relative vector in the world frame: a
target's offset ``dx, dy`` and velocity ``vx, vy``, a neighbour's offset and velocity, and the
UAV's own position from the map centre. A UAV steers relative to its own nose, so a network fed
world-frame vectors must first learn the trigonometry that turns them into "left" and "right".

``frame = "body"`` rotates each of those 2-vectors by minus the UAV's heading phi (read from the
observation's own ``cos phi, sin phi``), so that +x points along the nose and +y to its left:

    (u, v) -> (cos(phi) u + sin(phi) v, -sin(phi) u + cos(phi) v)

Nothing is added or lost: the heading stays in the input, so the rotation can be undone, presence
flags and the neighbours' last turn rates pass through, and the input size is unchanged.
``frame = "world"`` passes the observation through as it is (the paper's setting).

``memory = True`` appends, for every target slot, what the UAV remembers of that target from its
own earlier observations: the last position it saw the target at and the heading it saw it with,
dead-reckoned since at ``target_speed`` and mirrored at the walls as targets are (the tracker
policy's memory, ``policies/tracker.py``). Per slot, ``MEMORY_FEATURES`` = 7 values:

| value | meaning |
|---|---|
| ``known`` | 1 once the target has been seen this episode, else 0 (and the rest 0) |
| ``cos b, sin b`` | bearing of the estimate from the UAV (body frame: from its nose) |
| ``log(1 + d / d_o)`` | distance of the estimate, d_o the sensing range |
| ``cos psi, sin psi`` | the target's heading when last seen (body frame: relative to the UAV's) |
| ``age / T`` | steps since it was last seen, over the episode length (0 while in sight) |

The memory is a function of the UAV's own observation history only, so acting stays decentralised.
It must see whole episodes in order: ``__call__`` takes sequences ``[..., T, n, obs_dim]`` that start
at the episode's first observation (the replay buffer's and the rollout's layout), and ``step`` does
the same one step at a time for acting (``tests/test_features.py`` checks that the two agree).
"""

from __future__ import annotations

from typing import Any

import torch

from ..env.config import EnvConfig
from ..env.observations import OWN_FEATURES, TARGET_FEATURES, UAV_FEATURES, ObsLayout
from ..errors import SwarmtrackError

FRAMES = ("body", "world")
MEMORY_FEATURES = 7

# Column pairs that are 2-vectors, inside each block of the layout.
OWN_VECTORS = ((0, 1),)  # position from the map centre
TARGET_VECTORS = ((1, 2), (3, 4))  # offset, velocity
UAV_VECTORS = ((1, 2), (3, 4))  # offset, velocity


def _rotate(u: torch.Tensor, v: torch.Tensor, cos: torch.Tensor, sin: torch.Tensor):
    """The 2-vector (u, v) rotated by -phi, given cos(phi) and sin(phi)."""
    return cos * u + sin * v, -sin * u + cos * v


def _rotate_block(block: torch.Tensor, pairs, cos: torch.Tensor, sin: torch.Tensor) -> torch.Tensor:
    """block [..., k, F]; cos, sin [..., 1] -> the block with each column pair rotated by -phi."""
    out = block.clone()
    for a, b in pairs:
        out[..., a], out[..., b] = _rotate(block[..., a], block[..., b], cos, sin)
    return out


def body_frame(obs: torch.Tensor, layout: ObsLayout) -> torch.Tensor:
    """obs [..., obs_dim] in the world frame -> the same values with every 2-vector in the UAV's frame."""
    if obs.shape[-1] != layout.obs_dim:
        raise SwarmtrackError(f"observation has {obs.shape[-1]} values, the layout {layout} has {layout.obs_dim}")
    lead = obs.shape[:-1]
    cos, sin = obs[..., 2:3], obs[..., 3:4]  # [..., 1]
    own = _rotate_block(obs[..., :OWN_FEATURES].unsqueeze(-2), OWN_VECTORS, cos, sin).reshape(*lead, -1)
    targets = obs[..., layout.target_start : layout.uav_start].reshape(*lead, layout.n_targets, TARGET_FEATURES)
    uavs = obs[..., layout.uav_start :].reshape(*lead, layout.n_uavs - 1, UAV_FEATURES)
    targets = _rotate_block(targets, TARGET_VECTORS, cos, sin).reshape(*lead, -1)
    uavs = _rotate_block(uavs, UAV_VECTORS, cos, sin).reshape(*lead, -1)
    return torch.cat([own, targets, uavs], dim=-1)


def _fold(u: torch.Tensor, L: float) -> tuple[torch.Tensor, torch.Tensor]:
    """A coordinate moved in a straight line without walls -> (its place in [0, L] after every mirror at
    0 and L, +1 or -1: whether its direction along this axis is as it was). Mirroring a straight path
    at the walls is folding the unmirrored path back into the map."""
    r = torch.remainder(u, 2 * L)
    back = r > L
    return torch.where(back, 2 * L - r, r), 1.0 - 2.0 * back.to(u.dtype)


class TargetMemory:
    """Per UAV and target slot: where and heading which way the target was last seen, and how long ago.

    The estimate is the last sighting moved ``age`` steps on at ``target_speed`` and mirrored at the
    walls, in closed form from those three values, so acting step by step (``step``) and training on a
    whole sequence at once (``sequence``) compute it with the same operations.
    """

    def __init__(self, layout: ObsLayout, env: EnvConfig):
        self.layout, self.env = layout, env

    def _sightings(self, obs: torch.Tensor):
        """obs [..., n, obs_dim] -> (own position [..., n, 1, 2] m, seen [..., n, m], position [..., n, m, 2] m
        and unit heading [..., n, m, 2] of every target in sight)."""
        lay, env = self.layout, self.env
        own_xy = ((obs[..., 0:2] + 1.0) * (0.5 * env.map_size)).unsqueeze(-2)
        block = obs[..., lay.target_start : lay.uav_start].reshape(*obs.shape[:-1], lay.n_targets, TARGET_FEATURES)
        velocity = block[..., 3:5]
        heading = velocity / velocity.norm(dim=-1, keepdim=True).clamp(min=1e-12)
        return own_xy, block[..., 0] > 0.5, own_xy + block[..., 1:3] * env.obs_range, heading

    def _features(self, obs, own_xy, xy, heading, age, body: bool) -> torch.Tensor:
        """The memory block [..., n, m * MEMORY_FEATURES] from each slot's last sighting and its age."""
        env = self.env
        known = torch.isfinite(age)
        steps = torch.where(known, age, torch.zeros_like(age))
        travel = env.target_speed * env.dt * steps
        x, flip_x = _fold(xy[..., 0] + travel * heading[..., 0], env.map_size)
        y, flip_y = _fold(xy[..., 1] + travel * heading[..., 1], env.map_size)
        rel = torch.stack([x, y], -1) - own_xy
        dist = rel.norm(dim=-1, keepdim=True)
        bearing = rel / dist.clamp(min=1e-6)
        now = heading * torch.stack([flip_x, flip_y], -1)
        if body:  # rotate by minus the UAV's heading, as body_frame does
            c, s = obs[..., 2:3], obs[..., 3:4]  # [..., n, 1]
            bearing, now = (torch.stack(_rotate(u[..., 0], u[..., 1], c, s), -1) for u in (bearing, now))
        k = known.to(obs.dtype)
        feats = torch.cat([k[..., None], bearing, torch.log1p(dist / env.obs_range), now,
                           (steps / env.episode_limit)[..., None]], -1) * k[..., None]
        return feats.reshape(*obs.shape[:-1], -1)

    def initial_state(self, lead: tuple[int, ...]) -> dict[str, torch.Tensor]:
        """State for a batch of episodes at their start; lead is the shape before [n, m]."""
        shape = (*lead, self.layout.n_uavs, self.layout.n_targets)
        return {"xy": torch.zeros(*shape, 2), "heading": torch.zeros(*shape, 2),
                "age": torch.full(shape, float("inf"))}  # inf: not seen yet this episode

    def step(self, obs: torch.Tensor, state: dict[str, torch.Tensor], body: bool):
        """obs [..., n, obs_dim] of one step -> (features [..., n, m * MEMORY_FEATURES], next state)."""
        own_xy, seen, xy, heading = self._sightings(obs)
        state = {"xy": torch.where(seen[..., None], xy, state["xy"]),
                 "heading": torch.where(seen[..., None], heading, state["heading"]),
                 "age": torch.where(seen, torch.zeros_like(state["age"]), state["age"] + 1)}
        return self._features(obs, own_xy, state["xy"], state["heading"], state["age"], body), state

    def sequence(self, obs: torch.Tensor, body: bool) -> torch.Tensor:
        """obs [..., T, n, obs_dim], whole episodes from their start -> memory features [..., T, n, m * 7]."""
        own_xy, seen, xy, heading = self._sightings(obs)
        T = obs.shape[-3]
        t = torch.arange(T, device=obs.device).reshape(T, 1, 1).expand(seen.shape)
        last = torch.where(seen, t, torch.full_like(t, -1)).cummax(dim=-3).values  # [..., T, n, m]
        index = last.clamp(min=0)
        pick = index.unsqueeze(-1).expand(*index.shape, 2)
        age = torch.where(last >= 0, (t - last).to(obs.dtype), torch.full_like(last, float("inf"), dtype=obs.dtype))
        return self._features(obs, own_xy, xy.gather(-4, pick), heading.gather(-4, pick), age, body)


class Featuriser:
    """obs -> network input features, for one frame and layout (layout None: an opaque observation of
    some other environment, always passed through), with the target memory appended if ``memory``."""

    def __init__(self, frame: str, layout: ObsLayout | None, memory: bool = False, env: EnvConfig | None = None,
                 obs_dim: int | None = None):
        if frame not in FRAMES:
            raise SwarmtrackError(f"obs_frame must be one of {', '.join(FRAMES)}, got {frame!r}")
        if memory and (layout is None or env is None):
            raise SwarmtrackError("target_memory needs the tracking observation's layout and its environment config")
        self.frame, self.layout = frame, layout
        self.memory = TargetMemory(layout, env) if memory else None
        base = layout.obs_dim if layout is not None else obs_dim
        self.out_dim = None if base is None else base + (MEMORY_FEATURES * layout.n_targets if memory else 0)

    def _frame(self, obs: torch.Tensor) -> torch.Tensor:
        if self.frame == "world" or self.layout is None:
            return obs
        return body_frame(obs, self.layout)

    def initial_state(self, num_envs: int) -> Any:
        return None if self.memory is None else self.memory.initial_state((num_envs,))

    def step(self, obs: torch.Tensor, state: Any) -> tuple[torch.Tensor, Any]:
        """One step of acting: obs [B, n, obs_dim] -> (features [B, n, out_dim], next state)."""
        if self.memory is None:
            return self._frame(obs), state
        mem, state = self.memory.step(obs, state, self.frame == "body")
        return torch.cat([self._frame(obs), mem], -1), state

    def __call__(self, obs: torch.Tensor) -> torch.Tensor:
        """obs [..., T, n, obs_dim] (whole episodes from their start, if memory) -> [..., T, n, out_dim]."""
        if self.memory is None:
            return self._frame(obs)
        if obs.dim() < 3:
            raise SwarmtrackError(f"target memory needs [..., T, n, obs_dim] sequences, got shape {tuple(obs.shape)}")
        return torch.cat([self._frame(obs), self.memory.sequence(obs, self.frame == "body")], -1)
