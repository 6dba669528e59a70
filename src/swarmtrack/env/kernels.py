"""Compiled inner loops of the batched core: one step of B episodes, observations, global state.

Every function here is plain loops over envs, UAVs and targets compiled by numba, so that one call
steps the whole batch with no Python-level loop. The equations are those of
``docs/model.md`` (the environment model) and each carries its step number there. Arrays are batch-first:
``[B, n]`` for UAVs, ``[B, m]`` for targets. State arrays are float64 and updated in place.

Randomness is counter-based (splitmix64 finalisers over (episode key, stream, step, lane)), so env b's
episode depends only on its own key and never on the batch size or on the other envs.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

PI = math.pi
TWO_PI = 2.0 * math.pi

# The observation and global-state layout (documented in observations.py, which reads these): values
# per block. Defined here, in the kernels' own module, because numba compiles module globals in as
# constants and its on-disk cache only notices changes to this file.
OWN_FEATURES = 4  # x, y, cos, sin of the observer
TARGET_FEATURES = 5  # per target slot: present, dx, dy, vx, vy
UAV_FEATURES = 6  # per neighbour slot: present, dx, dy, cos, sin, last rate
UAV_STATE_FEATURES = 5  # per UAV in the state: x, y, cos, sin, last rate
TARGET_STATE_FEATURES = 4  # per target in the state: x, y, cos, sin

# Parameter vector layout (see VectorTrackingEnv._params): one float64 array instead of 15 arguments.
P_MAP, P_OBS, P_COMM, P_SAFE, P_V, P_AMAX, P_VT, P_WT, P_DT, P_SER_D, P_BSCALE, P_MOTION, P_NA = range(13)
N_PARAMS = 13
MOTION_CODES = {"straight": 0, "random_turn": 1, "evasive": 2}

# Random streams.
STREAM_RESET, STREAM_TURN = 0, 1

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_ONE = np.uint64(1)
_INV_2_53 = 1.0 / 9007199254740992.0


@njit(cache=True, inline="always")
def mix64(x):
    """splitmix64 finaliser: a bijection of uint64 with good avalanche."""
    x = (x ^ (x >> _S30)) * _MIX1
    x = (x ^ (x >> _S27)) * _MIX2
    return x ^ (x >> _S31)


@njit(cache=True, inline="always")
def derive(key, index):
    """A child key: independent streams for (key, index) pairs."""
    return mix64(key + _GOLDEN * (np.uint64(index) + _ONE))


@njit(cache=True, inline="always")
def uniform01(key, stream, counter, lane):
    """A float64 in [0, 1) that depends only on its four integer arguments."""
    h = derive(derive(derive(key, stream), counter), lane)
    return np.float64(h >> _S11) * _INV_2_53


@njit(cache=True, inline="always")
def wrap_angle(a):
    """Wrap to [-pi, pi); angles already inside are returned unchanged (the common case, and fast)."""
    if -PI <= a < PI:
        return a
    r = (a + PI) % TWO_PI - PI
    if r >= PI:  # guards the rounding of (tiny negative) % 2pi to exactly 2pi
        r -= TWO_PI
    return r


@njit(cache=True)
def wrap_angles(angles):
    """``wrap_angle`` of every element of a float64 array (any shape): the one wrap the package uses."""
    out = np.empty_like(angles)
    flat_in, flat_out = angles.reshape(-1), out.reshape(-1)
    for i in range(flat_in.size):
        flat_out[i] = wrap_angle(flat_in[i])
    return out


@njit(cache=True, inline="always")
def clip(x, lo, hi):
    return min(max(x, lo), hi)


@njit(cache=True)
def env_keys(seed, domain, num_envs):
    """The key of each env of a batch: (seed, domain, env index) -> uint64."""
    base = derive(mix64(np.uint64(seed)), domain)
    out = np.empty(num_envs, dtype=np.uint64)
    for b in range(num_envs):
        out[b] = derive(base, b)
    return out


@njit(cache=True)
def episode_keys(env_key, episode_index):
    out = np.empty(env_key.shape[0], dtype=np.uint64)
    for b in range(env_key.shape[0]):
        out[b] = derive(env_key[b], episode_index[b])
    return out


@njit(cache=True)
def draw_start(ep_key, p, n, m, spawn_fraction):
    """Random starts: positions uniform in the central square of side f*L, headings uniform."""
    B = ep_key.shape[0]
    L = p[P_MAP]
    side = spawn_fraction * L
    lo = 0.5 * (L - side)
    uav_xy = np.empty((B, n, 2))
    uav_heading = np.empty((B, n))
    target_xy = np.empty((B, m, 2))
    target_heading = np.empty((B, m))
    for b in range(B):
        lane = 0
        for i in range(n):
            uav_xy[b, i, 0] = lo + side * uniform01(ep_key[b], STREAM_RESET, 0, lane)
            uav_xy[b, i, 1] = lo + side * uniform01(ep_key[b], STREAM_RESET, 0, lane + 1)
            uav_heading[b, i] = -PI + TWO_PI * uniform01(ep_key[b], STREAM_RESET, 0, lane + 2)
            lane += 3
        for k in range(m):
            target_xy[b, k, 0] = lo + side * uniform01(ep_key[b], STREAM_RESET, 1, lane)
            target_xy[b, k, 1] = lo + side * uniform01(ep_key[b], STREAM_RESET, 1, lane + 1)
            target_heading[b, k] = -PI + TWO_PI * uniform01(ep_key[b], STREAM_RESET, 1, lane + 2)
            lane += 3
    return uav_xy, uav_heading, target_xy, target_heading


@njit(cache=True)
def heading_rate(action, n_actions, max_turn_rate):
    """Spec step 1: a = (2(k+1) - N_a - 1) / (N_a - 1) * a_max."""
    return (2.0 * (action + 1) - n_actions - 1.0) / (n_actions - 1.0) * max_turn_rate


@njit(cache=True)
def step_dynamics(uav_xy, uav_heading, last_rate, target_xy, target_heading, actions, ep_key, t, p, moving):
    """Spec steps 1-3 for every env, in place. Returns the index of a bad action row, or -1.

    Only the first ``moving`` UAVs move; the others (failed) stay where they are, straight (rate 0),
    and evasive targets see them there."""
    B, n = actions.shape
    m = target_xy.shape[1]
    L, v, dt = p[P_MAP], p[P_V], p[P_DT]
    vt, w, d_o = p[P_VT], p[P_WT], p[P_OBS]
    n_actions = int(p[P_NA])
    motion = int(p[P_MOTION])
    for b in range(B):  # validate everything before any state changes
        for i in range(n):
            if actions[b, i] < 0 or actions[b, i] >= n_actions:
                return b
    for b in range(B):
        # 1-2. UAVs move with the heading they had before this action, then turn.
        for i in range(n):
            if i >= moving:
                last_rate[b, i] = 0.0
                continue
            phi = uav_heading[b, i]
            rate = heading_rate(actions[b, i], n_actions, p[P_AMAX])
            uav_xy[b, i, 0] = clip(uav_xy[b, i, 0] + v * math.cos(phi) * dt, 0.0, L)
            uav_xy[b, i, 1] = clip(uav_xy[b, i, 1] + v * math.sin(phi) * dt, 0.0, L)
            uav_heading[b, i] = wrap_angle(phi + rate * dt)
            last_rate[b, i] = rate
        # 3. Targets move with their own heading, are mirrored at the walls, then turn.
        for k in range(m):
            psi = target_heading[b, k]
            x = target_xy[b, k, 0] + vt * math.cos(psi) * dt
            y = target_xy[b, k, 1] + vt * math.sin(psi) * dt
            if x < 0.0:
                x, psi = -x, PI - psi
            elif x > L:
                x, psi = 2.0 * L - x, PI - psi
            if y < 0.0:
                y, psi = -y, -psi
            elif y > L:
                y, psi = 2.0 * L - y, -psi
            x, y = clip(x, 0.0, L), clip(y, 0.0, L)  # only a step longer than the map reaches this
            target_xy[b, k, 0], target_xy[b, k, 1] = x, y
            turn = 0.0
            if motion != 0:
                turn = (2.0 * uniform01(ep_key[b], STREAM_TURN, t, k) - 1.0) * w * dt
            if motion == 2:  # evasive: turn away from the nearest UAV within obs_range
                best, bx, by = d_o, 0.0, 0.0
                found = False
                for i in range(n):
                    dx, dy = x - uav_xy[b, i, 0], y - uav_xy[b, i, 1]
                    d = math.sqrt(dx * dx + dy * dy)
                    if d <= best:
                        best, bx, by, found = d, dx, dy, True
                if found:
                    away = math.atan2(by, bx)
                    turn = clip(wrap_angle(away - wrap_angle(psi)), -w * dt, w * dt)
            target_heading[b, k] = wrap_angle(psi + turn)
    return -1


@njit(cache=True)
def rewards(uav_xy, target_xy, kappa, p, tracking, collision, boundary, ser, reward,
            nearest_target, nearest_uav, target_seen):
    """Spec steps 4-5 on the current positions; fills the output arrays."""
    B, n = tracking.shape
    m = target_xy.shape[1]
    L, d_o, d_c, d_s = p[P_MAP], p[P_OBS], p[P_COMM], p[P_SAFE]
    d_se, scale = p[P_SER_D], p[P_BSCALE]
    d_o2 = d_o * d_o
    c = 0.5 * L
    for b in range(B):
        for k in range(m):
            target_seen[b, k] = False
        total = 0.0
        pair_sum, pair_count = 0.0, 0
        for i in range(n):
            ux, uy = uav_xy[b, i, 0], uav_xy[b, i, 1]
            # tracking_i = max_k r_ik, r_ik = (d_o - d_ik)/d_o + 1 within d_o, else 0
            best_r, near = 0.0, np.inf
            for k in range(m):
                dx, dy = target_xy[b, k, 0] - ux, target_xy[b, k, 1] - uy
                d2 = dx * dx + dy * dy
                d = math.sqrt(d2)
                near = min(near, d)
                if d2 <= d_o2:  # the same test as observe(): tracked iff the target is in the observation
                    best_r = max(best_r, (d_o - d) / d_o + 1.0)
                    target_seen[b, k] = True
            # collision_i = min_{j != i} c_ij, c_ij = (d_ij - d_s)/d_s - 0.5 within d_s, else 0
            worst_c, near_u = 0.0, np.inf
            for j in range(n):
                if j == i:
                    continue
                dx, dy = uav_xy[b, j, 0] - ux, uav_xy[b, j, 1] - uy
                d = math.sqrt(dx * dx + dy * dy)
                near_u = min(near_u, d)
                if d <= d_s:
                    worst_c = min(worst_c, (d - d_s) / d_s - 0.5)
                if j > i and d <= d_c:
                    pair_sum += d
                    pair_count += 1
            # boundary_i = 1 - exp((d_iO - L/2) / boundary_scale) outside the inscribed circle
            d_center = math.sqrt((ux - c) ** 2 + (uy - c) ** 2)
            bnd = 1.0 - math.exp((d_center - c) / scale) if d_center > c else 0.0
            tracking[b, i], collision[b, i], boundary[b, i] = best_r, worst_c, bnd
            nearest_target[b, i], nearest_uav[b, i] = near, near_u
            total += best_r + worst_c + bnd
        # ser = (dbar - d_s)/(d_SE - d_s) over pairs within d_c; 0 when there is none
        s = 0.0
        if pair_count > 0:
            s = (pair_sum / pair_count - d_s) / (d_se - d_s)
        ser[b] = s
        reward[b] = total + kappa[b] * s


@njit(cache=True)
def observe(uav_xy, uav_heading, last_rate, target_xy, target_heading, p, obs):
    """Fill obs [B, n, D]; the layout is documented in observations.py (ObsLayout)."""
    B, n = uav_heading.shape
    m = target_heading.shape[1]
    L, d_o, d_c = p[P_MAP], p[P_OBS], p[P_COMM]
    v, vt, amax = p[P_V], p[P_VT], p[P_AMAX]
    d_o2, d_c2 = d_o * d_o, d_c * d_c  # compare squared distances: no sqrt per pair
    half = 0.5 * L
    t0 = OWN_FEATURES
    u0 = t0 + TARGET_FEATURES * m
    for b in range(B):
        for i in range(n):
            ux, uy, phi = uav_xy[b, i, 0], uav_xy[b, i, 1], uav_heading[b, i]
            o = obs[b, i]
            o[0] = (ux - half) / half
            o[1] = (uy - half) / half
            o[2] = math.cos(phi)
            o[3] = math.sin(phi)
            for k in range(m):
                base = t0 + TARGET_FEATURES * k
                dx, dy = target_xy[b, k, 0] - ux, target_xy[b, k, 1] - uy
                if dx * dx + dy * dy <= d_o2:
                    psi = target_heading[b, k]
                    o[base] = 1.0
                    o[base + 1] = dx / d_o
                    o[base + 2] = dy / d_o
                    o[base + 3] = vt * math.cos(psi) / v
                    o[base + 4] = vt * math.sin(psi) / v
                else:
                    for q in range(TARGET_FEATURES):
                        o[base + q] = 0.0
            slot = 0
            for j in range(n):
                if j == i:
                    continue
                base = u0 + UAV_FEATURES * slot
                slot += 1
                dx, dy = uav_xy[b, j, 0] - ux, uav_xy[b, j, 1] - uy
                if dx * dx + dy * dy <= d_c2:
                    pj = uav_heading[b, j]
                    o[base] = 1.0
                    o[base + 1] = dx / d_c
                    o[base + 2] = dy / d_c
                    o[base + 3] = math.cos(pj)
                    o[base + 4] = math.sin(pj)
                    o[base + 5] = last_rate[b, j] / amax
                else:
                    for q in range(UAV_FEATURES):
                        o[base + q] = 0.0


@njit(cache=True)
def global_state(uav_xy, uav_heading, last_rate, target_xy, target_heading, time_fraction, p, out):
    """Fill out [B, 5n + 4m + 1]: every UAV's and target's full state, then t/T."""
    B, n = uav_heading.shape
    m = target_heading.shape[1]
    half = 0.5 * p[P_MAP]
    amax = p[P_AMAX]
    for b in range(B):
        q = 0
        for i in range(n):
            out[b, q] = (uav_xy[b, i, 0] - half) / half
            out[b, q + 1] = (uav_xy[b, i, 1] - half) / half
            out[b, q + 2] = math.cos(uav_heading[b, i])
            out[b, q + 3] = math.sin(uav_heading[b, i])
            out[b, q + 4] = last_rate[b, i] / amax
            q += UAV_STATE_FEATURES
        for k in range(m):
            out[b, q] = (target_xy[b, k, 0] - half) / half
            out[b, q + 1] = (target_xy[b, k, 1] - half) / half
            out[b, q + 2] = math.cos(target_heading[b, k])
            out[b, q + 3] = math.sin(target_heading[b, k])
            q += TARGET_STATE_FEATURES
        out[b, q] = time_fraction
