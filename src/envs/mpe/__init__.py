"""PettingZoo MPE (mpe2) tasks behind the batched MultiAgentEnv interface.

``batch_env.MPEBatchEnv`` is the batch every task shares; one module per task (``spread``,
``tag_flee``, ``facmac_tag``), one per scripted prey (``flee_prey``, ``facmac_prey``), and the two
speed-ups of mpe2's AEC envs (``observe_once``, ``contact_forces``). See docs/envs.md.
"""
from envs.mpe.batch_env import MPEBatchEnv
from envs.mpe.facmac_tag import MPEFacmacTagEnv
from envs.mpe.spread import MPESpreadEnv
from envs.mpe.tag_flee import MPETagEnv

__all__ = ["MPEBatchEnv", "MPEFacmacTagEnv", "MPESpreadEnv", "MPETagEnv"]
