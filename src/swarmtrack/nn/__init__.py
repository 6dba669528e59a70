"""Networks shared by the learners: recurrent per-agent nets, mixers, input builders."""

from .networks import ActorSet, LinearMonotonicMixer, RecurrentAgentNet, agent_inputs, unroll_per_step

__all__ = ["ActorSet", "LinearMonotonicMixer", "RecurrentAgentNet", "agent_inputs", "unroll_per_step"]
