"""agents: SAC training per role (TorchRL), checkpoints and policies, and the bench runner.

Importing this package loads nothing heavy; torch and torchrl are imported by the modules that
need them (:mod:`agents.sac`, :mod:`agents.torchrl_env`, checkpoint loading).
"""
