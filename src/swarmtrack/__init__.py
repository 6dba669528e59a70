"""swarmtrack: cooperative multi-target tracking by UAV swarms with multi-agent reinforcement learning."""

__version__ = "0.1.0"
