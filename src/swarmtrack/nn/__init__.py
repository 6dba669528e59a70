"""Networks shared by the learners: recurrent per-agent nets, mixers, input builders."""

from .networks import LinearMonotonicMixer, RecurrentAgentNet, agent_inputs, unroll_per_step

__all__ = ["LinearMonotonicMixer", "RecurrentAgentNet", "agent_inputs", "unroll_per_step"]
