"""The tracking environment: batched core, PettingZoo wrapper, presets, metrics and spatial entropy."""

from .config import PARAMETERS, SCENARIOS, EnvConfig, make_config, ser_weight
from .core import EpisodeOverError, VectorTrackingEnv, compute_observations, compute_rewards, vector_env
from .entropy import entropy_distance, spatial_entropy
from .gym_vector import TrackingVectorEnv, gym_vector_env
from .observations import ObsLayout
from .pettingzoo_env import TrackingParallelEnv, aec_env, parallel_env

__all__ = [
    "PARAMETERS",
    "SCENARIOS",
    "EnvConfig",
    "EpisodeOverError",
    "ObsLayout",
    "TrackingParallelEnv",
    "TrackingVectorEnv",
    "VectorTrackingEnv",
    "aec_env",
    "compute_observations",
    "compute_rewards",
    "entropy_distance",
    "gym_vector_env",
    "make_config",
    "parallel_env",
    "ser_weight",
    "spatial_entropy",
    "vector_env",
]
