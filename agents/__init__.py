"""agents: SAC training per role (TorchRL), the TorchRL env, checkpoints, policies and the shield.

Also the option parsers every command shares (:mod:`agents.run_options`: ``--param`` and driver
specs; :mod:`agents.argcheck`; :mod:`agents.reward_option`). The bench is :mod:`bench`, which uses
the policies, the shield and these parsers, never the training. Importing this package loads
nothing heavy; torch and torchrl are imported by the modules that need them (:mod:`agents.sac`,
:mod:`agents.torchrl_env`, checkpoint loading).
"""
