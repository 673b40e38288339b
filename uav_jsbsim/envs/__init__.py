"""Gymnasium and PettingZoo environments over the simulation (the optional extra ``[envs]``).

``gymnasium.make("uav_jsbsim/FormationFollower-v0", backend="twin")`` after
``import uav_jsbsim.envs`` (or ``gymnasium.make("uav_jsbsim.envs:uav_jsbsim/FormationFollower-v0")``),
``uav_jsbsim/Waypoints-v0``; :func:`parallel_env` for PettingZoo. See docs/envs.md.
"""

from __future__ import annotations

try:
    import gymnasium
    import pettingzoo  # noqa: F401
except ImportError as exc:  # pragma: no cover - the extra is not installed
    from uav_jsbsim.errors import UserError

    raise UserError(
        f"uav_jsbsim.envs needs the optional extra: pip install 'uav-jsbsim[envs]' ({exc})"
    ) from None

from uav_jsbsim.envs.parallel import FormationParallelEnv, parallel_env
from uav_jsbsim.envs.single import FormationFollowerEnv, MemberEnv, WaypointsEnv

__all__ = ["FormationFollowerEnv", "FormationParallelEnv", "MemberEnv", "WaypointsEnv", "parallel_env"]

for _id, _cls in (
    ("uav_jsbsim/FormationFollower-v0", "FormationFollowerEnv"),
    ("uav_jsbsim/Waypoints-v0", "WaypointsEnv"),
):
    if _id not in gymnasium.registry:
        gymnasium.register(id=_id, entry_point=f"uav_jsbsim.envs.single:{_cls}")
