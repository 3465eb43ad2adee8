"""Learners' models: the schemas of the ``agent`` / ``network`` groups (``config``), actor / critic networks
(``networks``) and the DDPG assembly from TorchRL pieces (``ddpg.make_agent``). Training loops live in
:mod:`ris_thz.training`, running a policy in :mod:`ris_thz.evaluation`. Submodules are imported on use (torchrl
is heavy and ``ris_thz.config`` only needs the schemas)."""
