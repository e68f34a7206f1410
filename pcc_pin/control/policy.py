"""A learned linear residual on top of a control pipeline (eq. 17 with the tip IK): what
``examples/train_reach.py`` trains in ``pcc_pin.envs`` and what ``[controller] kind =
"policy"`` runs on the rig, through the same loop, allocation and watchdog::

    tau_a = tau_17 + clip(tau_max * W phi, -tau_max, tau_max)                      [N m]
    phi   = [c, dc / (10 rad/s), R_0^T (tip - tip_d) / L]                        (4n + 3,)

with ``c`` [rad], ``dc`` [rad/s] the estimator's curvature vectors and rates, ``tip`` the tip
seen in the frames, ``tip_d`` the target, ``R_0`` the base's rotation (``S_0``'s frame, as the
environments' observations), ``L`` the arm's length, ``W`` (2n, 4n + 3), ``tau_max`` (2n,).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..model.arm import SoftArm
from .pipeline import ControlPipeline, Tick

#: The rates' scale in ``phi`` [rad/s].
RATE_SCALE = 10.0


def policy_features(c: np.ndarray, dc: np.ndarray, tip: np.ndarray, target: np.ndarray,
                    length: float) -> np.ndarray:
    """``phi = [c, dc / RATE_SCALE, (tip - target) / L]`` (module docstring; ``tip`` and
    ``target`` [m] in ``S_0``'s frame)."""
    return np.concatenate([c, np.asarray(dc) / RATE_SCALE,
                           (np.asarray(tip) - np.asarray(target)) / length])


@dataclass(frozen=True)
class LinearResidual:
    """``W`` (2n, 4n + 3) and ``tau_max`` (2n,) [N m] of the residual (module docstring)."""

    W: np.ndarray
    tau_max: np.ndarray

    def __post_init__(self) -> None:
        W, t = np.asarray(self.W, dtype=float), np.asarray(self.tau_max, dtype=float)
        if W.ndim != 2 or t.shape != (W.shape[0],) or W.shape[1] != 2 * W.shape[0] + 3:
            raise InputError(f"a linear residual needs W (2n, 4n + 3) and tau_max (2n,), got "
                             f"{W.shape} and {t.shape}")
        if not (np.all(np.isfinite(W)) and np.all(np.isfinite(t)) and np.all(t > 0)):
            raise InputError("W must be finite and tau_max finite and > 0 [N m]")
        object.__setattr__(self, "W", W)
        object.__setattr__(self, "tau_max", t)

    def action(self, phi: np.ndarray) -> np.ndarray:
        """``clip(tau_max W phi, -tau_max, tau_max)`` [N m]."""
        return np.clip(self.tau_max * (self.W @ phi), -self.tau_max, self.tau_max)

    def save(self, path: str | Path) -> Path:
        """Write ``W`` and ``tau_max`` to an ``.npz``."""
        path = Path(path)
        np.savez(path, W=self.W, tau_max=self.tau_max)
        return path

    @classmethod
    def load(cls, path: str | Path, arm: SoftArm | None = None) -> LinearResidual:
        """Read :meth:`save`'s file; with ``arm``, check that it is sized for it."""
        try:
            with np.load(path) as z:
                out = cls(z["W"], z["tau_max"])
        except (OSError, KeyError, ValueError) as exc:
            raise InputError(f"{str(path)!r} is not a linear residual policy (.npz with W and "
                             f"tau_max): {str(exc).splitlines()[0]}") from exc
        if arm is not None and out.W.shape[0] != arm.nq:
            raise InputError(f"the policy {str(path)!r} is for {out.W.shape[0] // 2} segments, "
                             f"the arm has {arm.n_segments}")
        return out


class ResidualPipeline:
    """``pipeline``'s tick with the policy's residual added to its moments (module
    docstring); everything else (estimator, reference, IK, reach check) is ``pipeline``'s."""

    def __init__(self, pipeline: ControlPipeline, policy: LinearResidual) -> None:
        if policy.W.shape[0] != pipeline.arm.nq:
            raise InputError(f"the policy is for {policy.W.shape[0] // 2} segments, the arm "
                             f"has {pipeline.arm.n_segments}")
        self.pipeline, self.policy = pipeline, policy
        self.arm = pipeline.arm
        base = self.arm.base
        self._R0T, self._p0 = base[:3, :3].T.copy(), base[:3, 3].copy()
        self._length = float(self.arm.lengths.sum())

    def check_reference(self, duration: float) -> None:
        self.pipeline.check_reference(duration)

    def tick(self, t: float, frames: Sequence[np.ndarray], stamp: float | None = None
             ) -> Tick:
        tick = self.pipeline.tick(t, frames, stamp)
        est, R, p0 = self.pipeline.estimator, self._R0T, self._p0
        phi = policy_features(est.c, est.dc, R @ (tick.tip - p0), R @ (tick.tip_des - p0),
                              self._length)
        return dataclasses.replace(tick, tau_a=tick.tau_a + self.policy.action(phi))
