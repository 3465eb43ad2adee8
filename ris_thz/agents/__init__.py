"""DDPG agent: networks (``networks``), TorchRL assembly (``ddpg.make_agent``), running a trained policy
(``policy.evaluate_policy``) and the Hydra schemas (``config``). Submodules are imported on use (torchrl is
heavy and ``ris_thz.config`` only needs the schemas)."""
