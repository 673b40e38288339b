"""The surface actuators' law, written once (``@kernel``): JSBSim's ``<actuator>``, lag and rate limit.

Per surface, JSBSim's ``FGActuator::Run`` (its reference manual, "actuator"; the component's
source) does, on every frame of period ``dt``:

* the lag ``C1 / (s + C1)`` (``C1 = 1 / tau``) by Tustin's rule,
  ``y_k = ca (u_k + u_k-1) + cb y_k-1`` with ``ca = dt C1 / (2 + dt C1)``,
  ``cb = (2 - dt C1) / (2 + dt C1)``;
* then the rate limit on the lag's output: ``y_k`` at most ``R dt`` from the last limited output
  (the lag's own memory does not see the limit);
* then the clip to the surface's travel (the twin's step clips the command it is handed).

The first frame after an initial condition passes its input through and fills the memories with
it (JSBSim's ``initialized`` flag): :func:`actuators_reset`.
"""

from __future__ import annotations

import numpy as np

from uav_jsbsim.kernels import kernel

__all__ = ["ACT_CA", "ACT_CB", "ACT_STEP", "actuators_reset", "actuators_step"]

#: columns of the (3, 3) coefficients: Tustin's ca, cb and the largest move per frame R dt (rad)
ACT_CA, ACT_CB, ACT_STEP = 0, 1, 2


@kernel
def actuators_step(coef: np.ndarray, memory: np.ndarray, commands: np.ndarray) -> None:
    """Advance every member's three actuators one frame on ``commands`` (N, 4), in place.

    ``coef`` (3, 3): per surface [ca, cb, R dt]; ``memory`` (N, 3, 3): per member and surface
    [lag input, lag output, rate-limited output] of the last frame (updated). On return the
    surface columns 0-2 of ``commands`` hold the actuators' outputs (before the clip), the
    throttle column is untouched. Same floating-point operations, in the same order, as JSBSim's
    ``FGActuator::Lag`` and ``FGActuator::RateLimit``.
    """
    for i in range(commands.shape[0]):
        for j in range(3):
            m = memory[i, j]
            u = commands[i, j]
            y = coef[j, ACT_CA] * (u + m[0]) + m[1] * coef[j, ACT_CB]
            m[0] = u
            m[1] = y
            step = coef[j, ACT_STEP]
            delta = y - m[2]
            if delta > step:
                y = m[2] + step
            if delta < -step:
                y = m[2] - step
            m[2] = y
            commands[i, j] = y


@kernel
def actuators_reset(memory: np.ndarray, commands: np.ndarray) -> None:
    """JSBSim's first frame: every memory (N, 3, 3) set to the surface commands of ``commands`` (N, 4)."""
    for i in range(commands.shape[0]):
        for j in range(3):
            for c in range(3):
                memory[i, j, c] = commands[i, j]
