"""The paper's experiments: profiles of (scenario, learner, seed) grids, their backends, and aggregation."""

from .profiles import PROFILES, GridEntry, Profile, get_profile

__all__ = ["PROFILES", "GridEntry", "Profile", "get_profile"]
