"""Gymnasium environments on the compiled kernel (extra ``quadpilot[gym]``).

Importing this package registers the environments' ids with Gymnasium, each with a native
vector environment for ``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``:

- ``quadpilot/Hover-v0``: reach and hold a point (:mod:`quadpilot.envs.hover`);
- ``quadpilot/Waypoints-v0``: visit a sequence of waypoints (:mod:`quadpilot.envs.waypoints`);
- ``quadpilot/Hurdles-v0``: reach a goal past hurdles seen by a horizontal range sensor
  (:mod:`quadpilot.envs.hurdles`).

``import quadpilot`` never imports this package (nor Gymnasium).
"""

from __future__ import annotations

try:
    import gymnasium
except ImportError as error:  # pragma: no cover - the message is the point
    raise ImportError("quadpilot.envs needs Gymnasium: pip install 'quadpilot[gym]'") from error

from quadpilot.envs._base import QuadpilotEnv, QuadpilotVectorEnv
from quadpilot.envs.hover import DEFAULT_REWARD, HoverEnv, HoverVectorEnv
from quadpilot.envs.hurdles import HurdlesEnv, HurdlesVectorEnv
from quadpilot.envs.waypoints import WaypointsEnv, WaypointsVectorEnv

__all__ = ["DEFAULT_REWARD", "HoverEnv", "HoverVectorEnv", "HurdlesEnv", "HurdlesVectorEnv",
           "QuadpilotEnv", "QuadpilotVectorEnv", "WaypointsEnv", "WaypointsVectorEnv"]

for _name, _module, _single, _vector in (
        ("Hover-v0", "hover", "HoverEnv", "HoverVectorEnv"),
        ("Waypoints-v0", "waypoints", "WaypointsEnv", "WaypointsVectorEnv"),
        ("Hurdles-v0", "hurdles", "HurdlesEnv", "HurdlesVectorEnv")):
    if f"quadpilot/{_name}" not in gymnasium.registry:
        gymnasium.register(id=f"quadpilot/{_name}",
                           entry_point=f"quadpilot.envs.{_module}:{_single}",
                           vector_entry_point=f"quadpilot.envs.{_module}:{_vector}")
