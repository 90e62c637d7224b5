"""The shared actor-critic policy of DESIGN.md."""

from colmar.policy.network import ColmarPolicy, PolicyConfig

__all__ = ["ColmarPolicy", "PolicyConfig"]
