"""Networks shared by the learners: recurrent per-agent nets, mixers, input builders."""

from .features import Featuriser, body_frame
from .networks import ActorSet, LinearMonotonicMixer, RecurrentAgentNet, agent_inputs, unroll_per_step
from .sets import EntitySetEncoder, InputLayout

__all__ = ["Featuriser", "body_frame", "ActorSet", "LinearMonotonicMixer", "RecurrentAgentNet", "agent_inputs",
           "unroll_per_step", "EntitySetEncoder", "InputLayout"]
