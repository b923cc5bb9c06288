"""A plan's files: its arrays as a .npz archive, and its feedforward as CSV.

`Plan.Save` writes and `Plan.Load` reads the archive (checking that its
arrays agree with each other and, given a problem, with the problem's model,
grid and limits); `Plan.SaveFeedforwardCsv` writes the commands at the grid
points.  They are the mixin `PlanFiles` of `spacebot.planning.plan.Plan`.
"""

from __future__ import annotations

import io
import logging
import os
import zipfile
from typing import Optional

import numpy as np

from spacebot.core.errors import ConfigError
from spacebot.core.files import atomic_write_bytes, atomic_write_csv
from spacebot.core.limits import MOTOR
from spacebot.planning.problem import PathProblem
from spacebot.planning.timing import times_from_speeds
from spacebot.system.signature import ModelSignature

_logger = logging.getLogger(__name__)


class PlanFiles:
    """The file methods of `Plan` (a mixin)."""

    def Save(self, filename: "str | os.PathLike") -> None:
        """Writes the plan's arrays to a .npz file (atomically)."""
        buffer = io.BytesIO()
        np.savez(
            buffer, s=self.s, sdot=self.sdot, sddot=self.sddot, t=self.t,
            method=self.method, status=self.status,
            limit_names=np.array(self.limit_names),
            model_signature=(
                "" if self.problem is None else str(self.problem.dynamics.model_signature)
            ),
            # The limits it was made for (`Rows.LimitsText`).
            limits="" if self.problem is None else self.problem.dynamics.LimitsText(),
            # The path as the arm's joint angles at the grid (N, na) [rad], so
            # that a loaded plan can be compared with another task's path.
            q=self.PathJointAngles(),
        )
        atomic_write_bytes(filename, buffer.getvalue())

    @classmethod
    def Load(cls, filename: "str | os.PathLike",
             problem: Optional[PathProblem] = None) -> "PlanFiles":
        """Reads a plan written by `Save`; attach the problem to evaluate it."""
        if not os.path.isfile(filename):
            raise ConfigError(f"{filename}: no such file")
        if not zipfile.is_zipfile(filename):
            raise ConfigError(
                f"{filename}: not a spacebot plan (not an .npz archive: another kind "
                "of file, or cut short)"
            )
        try:
            with np.load(os.fspath(filename)) as data:
                plan = cls(
                    s=data["s"], sdot=data["sdot"], sddot=data["sddot"], t=data["t"],
                    method=str(data["method"]), status=str(data["status"]),
                    problem=None, limit_names=[str(n) for n in data["limit_names"]],
                )
                signature = ModelSignature.Parse(str(data["model_signature"])) if (
                    "model_signature" in data.files) else None
                if "q" in data.files and data["q"].size:
                    plan.path_q = np.array(data["q"])
                planned_for = str(data["limits"]) if "limits" in data.files else ""
        except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile) as e:
            raise ConfigError(f"{filename}: not a spacebot plan ({e})") from None
        _check_consistent(filename, plan)
        if problem is not None:
            if signature and not signature.SameModel(problem.dynamics.model_signature):
                raise ConfigError(
                    f"{filename}: the plan was made for another model "
                    f"({signature.system_file}) than the problem's "
                    f"({problem.dynamics.system_file})"
                )
            if len(problem.s) != len(plan.s) or not np.allclose(problem.s, plan.s):
                raise ConfigError(
                    f"{filename}: the plan's grid does not match the problem's"
                )
            ours = problem.dynamics.LimitsText()
            if planned_for and planned_for != ours:
                # Checking a plan against other limits is what `check` is for:
                # attached, and said.
                plan.status += f" (planned for other limits: {planned_for}; now {ours})"
                _logger.info("%s: planned for other limits than the problem's", filename)
            plan.problem = problem
        return plan

    def SaveFeedforwardCsv(self, filename: "str | os.PathLike") -> None:
        """Writes t, S, S', S'', q, the jet forces and joint torques at the grid
        points as CSV (atomically): each point's values with the S'' of the
        interval that starts there (the last: of the one that ends there)."""
        dyn = self._dyn()
        c, _ = self.CommandCubics()
        commands = np.vstack([c[:, 0], c[-1:].sum(axis=1)])
        motors = [n for n, g in zip(dyn.limit_names, dyn.row_groups) if g == MOTOR]
        names = ["t_s", "S", "Sdot", "Sddot"]
        names += [f"q_{n}_rad" for n in motors]
        names += [f"F_{n}_N" for n in dyn.jets.names]
        names += [f"tau_{n}_Nm" for n in motors]
        columns = [self.t, self.s, self.sdot, self.sddot_at_grid, dyn.kinematics.q,
                   commands]
        wheels = self.problem.robot.wheels if dyn.actuation.uses_wheels else None
        if wheels is not None:
            # The wheels' torques hold the attitude: their feedforward too.
            values, _ = self.IntervalForces()
            moments = np.vstack([values[:, 0, :3], values[-1:, -1, :3]])
            columns.append(wheels.TorquesFromMoment(moments))
            names += [f"tau_{n}_Nm" for n in wheels.names]
        atomic_write_csv(filename, names, np.column_stack(columns))


def _check_consistent(filename, plan: "PlanFiles") -> None:
    """t and S'' of a loaded plan must follow from its S' (an edited file whose
    arrays disagree would be checked or simulated as something it is not)."""
    n = len(plan.s)
    shapes = (plan.sdot.shape == (n,) and plan.t.shape == (n,)
              and plan.sddot.shape == (n - 1,))
    if n < 2 or not shapes:
        raise ConfigError(f"{filename}: not a spacebot plan (arrays of mismatched sizes)")
    if not all(np.all(np.isfinite(a)) for a in (plan.s, plan.sdot, plan.sddot, plan.t)):
        raise ConfigError(f"{filename}: the plan holds values that are not finite")
    t = plan.t[0] + times_from_speeds(plan.s, plan.sdot)
    sddot = np.diff(plan.sdot**2) / (2.0 * np.diff(plan.s))
    scale = max(1.0, float(np.max(np.abs(plan.sddot))))
    for name, ours, theirs, tol in (("t", t, plan.t, 1e-9 * max(1.0, plan.t[-1])),
                                    ("S''", sddot, plan.sddot, 1e-7 * scale)):
        bad = np.flatnonzero(np.abs(ours - theirs) > tol)
        if bad.size:
            k = int(bad[0])
            raise ConfigError(
                f"{filename}: the plan's {name} does not follow from its S' (at grid "
                f"point {k}, S = {plan.s[k]:.6g}: {theirs[k]:.6g} against "
                f"{ours[k]:.6g}); was the file edited? Scale a plan's time with "
                "Plan.WithTimeScale"
            )
