"""Gymnasium environments on the compiled kernel (extra ``quadpilot[gym]``).

Importing this package registers the environments' ids with Gymnasium:

- ``quadpilot/Hover-v0``: reach and hold a point (:mod:`quadpilot.envs.hover`), with a native
  vector environment for ``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``.

``import quadpilot`` never imports this package (nor Gymnasium).
"""

from __future__ import annotations

try:
    import gymnasium
except ImportError as error:  # pragma: no cover - the message is the point
    raise ImportError("quadpilot.envs needs Gymnasium: pip install 'quadpilot[gym]'") from error

from quadpilot.envs.hover import DEFAULT_REWARD, HoverEnv, HoverVectorEnv

__all__ = ["DEFAULT_REWARD", "HoverEnv", "HoverVectorEnv"]

if "quadpilot/Hover-v0" not in gymnasium.registry:
    gymnasium.register(
        id="quadpilot/Hover-v0",
        entry_point="quadpilot.envs.hover:HoverEnv",
        vector_entry_point="quadpilot.envs.hover:HoverVectorEnv",
    )
