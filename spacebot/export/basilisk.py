"""A plan as a Basilisk scenario: the spacecraft in Basilisk's conventions,
the commands per control period, and a runnable replay.

Basilisk (AVS Lab, https://hanspeterschaub.info/basilisk) builds a spacecraft
as a rigid hub with state effectors on it.  `ExportBasilisk` writes, in one
folder:

- ``spacecraft.json``: the hub, one `spinningBodyNDOFStateEffector` body per
  arm joint and one `thrusterDynamicEffector` thruster per valve, in
  Basilisk's own names and frames (`BasiliskSpacecraft`), the replay's
  settings, and the mass properties of the whole system at the start;
- ``thruster_on_times.csv``: ``t_s``, then per thruster the on-time [s] it
  fires from the start of the period at ``t_s`` (`OnTimeCommands`);
- ``joint_torques.csv``: ``t_s``, then per joint the mean motor torque of the
  plan over that period [N m] (its impulse over the period, held);
- ``joint_trajectory.csv``: ``t_s``, the planned ``q_<joint>_rad`` and
  ``qdot_<joint>_rad_s`` at the period boundaries (for the joint servo);
- ``replay.py``: a Basilisk scenario that builds the spacecraft from those
  files, plays the commands and prints one JSON object
  (`spacebot/export/basilisk_replay.py`, copied; it needs Basilisk and NumPy,
  not spacebot).

Frames (Basilisk's): N inertial; B the hub's body frame, which is spacebot's
base frame B (the base body's frame in the robot file), at the origin of N
and aligned with it at t = 0.  Each arm joint i is a spinning body whose
frame S_i is the joint's frame on its child body (on the joint axis, turning
with the child; Drake's ``frame_on_child``); its parent frame P is B for the
first joint and S_(i-1) after.  ``r_SP_P`` is the position of S's origin from
P's in P, ``dcm_S0P`` the direction cosine matrix [S0 P] (P components to S
components) at theta = 0, ``sHat_S`` the spin axis in S.  Each body's mass
properties are those of the child body and every body welded to it (the
payload on the last), ``r_ScS_S`` its centre of mass from S's origin and
``ISPntSc_S`` its inertia about that centre of mass, in S.  Units: SI
(kg, m, kg m^2, s, N, N m, rad).

Thrusters.  Basilisk's thrusters push one way: a one-way jet of spacebot is
one thruster; a two-way jet (min_force_N < 0) is two opposed valves on the
same line of action, ``<jet>+`` along direction_B and ``<jet>-`` against it
(as spacebot's own on/off flight models it).  Each thruster fires at the
jet's full force (max_force_N, or -min_force_N for ``-``); ``r_TB_B`` is a
point on the jet's line of action (the system file's p_BJ) and ``tHat_B``
the direction of the force on the spacecraft.  A failed jet keeps its
thrusters, never fired.

On-times.  Per control period T, each valve's request is the plan's mean
force over the period (its impulse / T) -- what `spacebot simulate --variant
pwm` requests too -- and the modulation rule is spacebot's own
(`spacebot.simulation.pwm.ModulateSequence`: a minimum on-time, the
undelivered impulse carried into the next period), so the file holds the
same pulses the simulated modulator fires, and over the plan each valve
delivers its planned impulse to within one minimum impulse bit.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Optional

import numpy as np
from pydrake.multibody.tree import BodyIndex

from spacebot.core.errors import ConfigError
from spacebot.core.files import (
    atomic_write_csv,
    atomic_write_text,
    publish_folder,
    stage_folder,
)
from spacebot.planning.accuracy import HOLD_S
from spacebot.simulation.pwm import (
    CheckMinOnTimes,
    ModulateSequence,
    PeriodFromHz,
    PeriodMeans,
)

__all__ = [
    "DEFAULT_CONTROL_HZ", "EXPORT_TARGETS", "REPLAY_STEP_S", "ExportBasilisk",
    "BasiliskSpacecraft", "BasiliskExport", "BasiliskPython", "OnTimeCommands",
    "ReadReplayLog", "RunReplay", "SystemMassProperties", "Valves",
]

EXPORT_TARGETS = ("basilisk",)
# The control rate of the commands when none is given [Hz] (spacebot's on/off
# flight's default, `spacebot.simulation.options.DEFAULT_PWM_HZ`).
DEFAULT_CONTROL_HZ = 50.0
# The replay's integration step [s]: Basilisk's thruster effector switches a
# valve off at the first integration stage past its on-time, so a pulse is
# realised to within about a step.  Measured on a single 12.3 ms pulse: the
# impulse is 1.1 % short at 1 ms steps, 0.14 % over at 0.1 ms.
REPLAY_STEP_S = 5e-5
# The replay's joint servo (PD on the planned joint angles, added to the
# feedforward torques), the gains of spacebot's Monte Carlo campaigns
# (`spacebot.config.studies`) [N m/rad, N m s/rad].
SERVO_KP, SERVO_KD = 200.0, 40.0
# The servo's rate in the replay [Hz] (a joint servo loop's usual kilohertz).
SERVO_HZ = 1000.0
# The file formats this module writes (spacecraft.json's "format").
FORMAT = "spacebot-basilisk-1"
REPLAY_SOURCE = Path(__file__).with_name("basilisk_replay.py")
FILES = ("spacecraft.json", "thruster_on_times.csv", "joint_torques.csv",
         "joint_trajectory.csv", "replay.py")


@dataclasses.dataclass(frozen=True)
class Valve:
    """One Basilisk thruster: a one-way valve of a spacebot jet."""

    name: str
    jet: int        # the jet's index in file order
    sign: float     # +1: along the jet's direction_B; -1: against it
    force_N: float  # its force when open [N]


def Valves(robot) -> list[Valve]:
    """The thrusters of robot's jets (a two-way jet: two valves, + then -)."""
    valves = []
    for j, jet in enumerate(robot.config.jets):
        if jet.min_force_N < 0:
            valves += [Valve(f"{jet.name}+", j, 1.0, float(jet.max_force_N)),
                       Valve(f"{jet.name}-", j, -1.0, float(-jet.min_force_N))]
        else:
            valves.append(Valve(jet.name, j, 1.0, float(jet.max_force_N)))
    return valves


def OnTimeCommands(plan, jet_means: np.ndarray, period: float):
    """The valves' on-times per control period: (on_times (n, v) [s],
    valves).  jet_means (n, nj) [N]: the plan's mean jet forces over each
    period (`PeriodMeans`), saturated here at the plan's limits, split
    between the valves of two-way jets and modulated by `ModulateSequence`
    (the jets' minimum on-times, carry forward)."""
    jets = plan.problem.dynamics.jets
    scale = plan.problem.dynamics.actuator_scale
    means = np.clip(jet_means, jets.lower * scale, jets.upper * scale)
    valves = Valves(plan.problem.robot)
    requests = np.column_stack([np.maximum(v.sign * means[:, v.jet], 0.0)
                                for v in valves])
    on_times = ModulateSequence(
        requests, [v.force_N for v in valves], period,
        [jets.min_on_time_s[v.jet] for v in valves], carry_forward=True)
    return on_times, valves


def _Bodies(plant, body) -> list:
    """body and every body welded to it (their indices)."""
    return [b.index() for b in plant.GetBodiesWeldedTo(body)]


def _MassProperties(plant, context, frame, bodies) -> dict:
    """The mass [kg], centre of mass in frame [m] and inertia about it in
    frame [kg m^2] of bodies."""
    M = plant.CalcSpatialInertia(context, frame, bodies)
    mass = float(M.get_mass())
    com = np.asarray(M.get_com(), dtype=float) if mass > 0 else np.zeros(3)
    inertia = M.Shift(com).CalcRotationalInertia().CopyToFullMatrix3() if mass > 0 \
        else np.zeros((3, 3))
    return {"mass_kg": mass, "com_m": com, "inertia_kgm2": inertia}


def SystemMassProperties(robot, q_arm) -> dict:
    """The whole system's mass [kg], centre of mass in B [m] and inertia
    about it in B [kg m^2] with the arm at q_arm (rad), from Drake's plant."""
    plant = robot.plant
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, robot.FullPositions(np.asarray(q_arm, dtype=float)))
    bodies = [BodyIndex(i) for i in range(1, plant.num_bodies())]  # all but the world
    return _MassProperties(plant, context, robot.base_body.body_frame(), bodies)


def BasiliskSpacecraft(robot, q0) -> dict:
    """The hub, the arm's spinning bodies and the thrusters of robot in
    Basilisk's conventions (the module docstring), the arm starting at q0
    (rad), as plain Python for JSON."""
    plant = robot.plant
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, robot.FullPositions(np.zeros(robot.num_arm_joints)))
    base = robot.base_body
    hub = _MassProperties(plant, context, base.body_frame(), _Bodies(plant, base))
    joints, parent_frame, parent_body = [], base.body_frame(), base
    for i, joint in enumerate(robot.arm_joints):
        if joint.parent_body().index() not in _Bodies(plant, parent_body):
            raise ConfigError(
                f"{robot.system_file}: arm joint {joint.name()!r} is not on the body "
                f"the joint before it moves ({parent_body.name()}): Basilisk's N-DOF "
                "spinning-body effector takes a serial chain")
        S = joint.frame_on_child()
        X_PS = S.CalcPose(context, parent_frame)  # at theta = 0: F = M
        child = joint.child_body()
        props = _MassProperties(plant, context, S, _Bodies(plant, child))
        joints.append({
            "name": joint.name(),
            "parent": "hub" if i == 0 else robot.arm_joints[i - 1].name(),
            "r_SP_P_m": X_PS.translation().tolist(),
            # [S0 P]: P components to S components (Drake's R_PS transposed).
            "dcm_S0P": X_PS.rotation().matrix().T.tolist(),
            "sHat_S": np.asarray(joint.revolute_axis(), dtype=float).tolist(),
            "mass_kg": props["mass_kg"],
            "r_ScS_S_m": props["com_m"].tolist(),
            "ISPntSc_S_kgm2": props["inertia_kgm2"].tolist(),
            "theta_init_rad": float(q0[i]),
            "thetaDot_init_rad_s": 0.0,
            "max_torque_Nm": float(robot.motor_max_Nm[i]),
        })
        parent_frame, parent_body = S, child
    thrusters = []
    for valve in Valves(robot):
        jet = robot.config.jets[valve.jet]
        thrusters.append({
            "name": valve.name,
            "jet": jet.name,
            "r_TB_B_m": [float(x) for x in jet.p_BJ],
            "tHat_B": (valve.sign * robot.u_B[valve.jet]).tolist(),
            "max_thrust_N": valve.force_N,
            "isp_s": jet.isp_s,
            "min_on_time_s": float(jet.min_on_time_s),
        })
    return {
        "hub": {
            "mHub_kg": hub["mass_kg"],
            "r_BcB_B_m": hub["com_m"].tolist(),
            "IHubPntBc_B_kgm2": hub["inertia_kgm2"].tolist(),
            # spacebot's base displacement is its base body's centre of mass's.
            "base_com_B_m": np.asarray(robot.p_BBcm_B, dtype=float).tolist(),
        },
        "joints": joints,
        "thrusters": thrusters,
    }


@dataclasses.dataclass
class BasiliskExport:
    """What `ExportBasilisk` wrote: the folder and its numbers."""

    folder: Path
    control_period_s: float
    duration_s: float
    t: np.ndarray           # the periods' starts (n,) [s]
    on_times: np.ndarray    # (n, valves) [s]
    torques: np.ndarray     # (n, na) [N m]
    valves: list

    def Summary(self) -> dict:
        return {
            "out": os.fspath(self.folder),
            "files": list(FILES),
            "control_hz": 1.0 / self.control_period_s,
            "periods": int(len(self.t)),
            "duration_s": self.duration_s,
            "thrusters": [v.name for v in self.valves],
            "thruster_impulse_Ns": (self.on_times.sum(axis=0) * np.array(
                [v.force_N for v in self.valves])).tolist(),
        }


def ExportBasilisk(plan, out: "str | os.PathLike", control_hz: float = DEFAULT_CONTROL_HZ,
                   hold_s: float = HOLD_S, source: Optional[dict] = None
                   ) -> BasiliskExport:
    """Writes plan as a Basilisk scenario into the folder out (the module
    docstring): the commands per period of 1 / control_hz over the plan and
    hold_s [s] at rest after it.  The folder appears complete or not at all
    (written beside it, then renamed; an earlier export there is replaced).
    source: what the plan is of (task, system files), recorded in
    spacecraft.json."""
    period = PeriodFromHz(control_hz, "--control-hz")
    if plan.problem is None:
        raise ConfigError("the plan has no problem attached; load it with its task")
    problem = plan.problem
    if problem.actuation.uses_wheels:
        raise ConfigError(
            f"export --to basilisk: mode {problem.actuation.name} holds the attitude with "
            "reaction wheels, which the export does not write; export a plan in mode "
            "held or free (--mode held)")
    robot = problem.robot
    CheckMinOnTimes(problem.dynamics.jets, period, "--control-hz", control_hz)
    if period > plan.duration:
        raise ConfigError(f"--control-hz {control_hz:g}: the control period {period:g} "
                          f"s is longer than the plan ({plan.duration:.6g} s)")
    out = Path(out)
    # Whole periods over the plan and the hold after it; the commands' means
    # over each (the feedforward built once, jets and motors together).
    n = int(math.ceil((plan.duration + hold_s) / period - 1e-9))
    t = np.arange(n) * period
    means = PeriodMeans(plan.FeedforwardTrajectory(), period, n)
    nj, na = robot.num_jets, robot.num_arm_joints
    on_times, valves = OnTimeCommands(plan, means[:, :nj], period)
    torques = means[:, nj:nj + na]
    t_ref = np.append(t, len(t) * period)
    state = plan.Evaluate(np.minimum(t_ref, plan.duration))
    qdot = np.where((t_ref <= plan.duration)[:, None], state["qdot"], 0.0)
    q0 = state["q"][0]
    spacecraft = BasiliskSpacecraft(robot, q0)
    system = SystemMassProperties(robot, q0)
    isp = [th["isp_s"] for th in spacecraft["thrusters"]]
    document = {
        "format": FORMAT,
        "source": (source or {}) | {
            "system": robot.system_file,
            "model_signature": str(problem.dynamics.model_signature),
            "method": plan.method,
            "plan_duration_s": plan.duration,
        },
        "units": "SI: kg, m, kg m^2, s, N, N m, rad",
        "frames": ("N inertial; B the hub (spacebot's base frame), at N's origin and "
                   "aligned with N at t = 0; S_i each joint's frame on its child body; "
                   "dcm_S0P = [S0 P] maps P components to S components"),
        **spacecraft,
        "system_at_start": {
            "mass_kg": system["mass_kg"],
            "com_B_m": system["com_m"].tolist(),
            "inertia_about_com_B_kgm2": system["inertia_kgm2"].tolist(),
        },
        "replay": {
            "control_period_s": period,
            "duration_s": len(t) * period,
            "plan_duration_s": plan.duration,
            "integration_step_s": REPLAY_STEP_S,
            "joint_servo": {"kp_Nm_rad": SERVO_KP, "kd_Nms_rad": SERVO_KD,
                            "rate_hz": SERVO_HZ},
            # A tank at the hub's centre of mass feeds the thrusters when they
            # have an Isp (its propellant's mass is taken from the hub's, so
            # the total is the plant's at the start).
            "tank": None if any(i is None for i in isp) else {
                "propellant_kg": min(1.0, 0.01 * spacecraft["hub"]["mHub_kg"]),
                "radius_m": 0.1,
            },
        },
        "files": {
            "thruster_on_times": "thruster_on_times.csv",
            "joint_torques": "joint_torques.csv",
            "joint_trajectory": "joint_trajectory.csv",
        },
    }
    names = robot.motor_names
    stage = stage_folder(out, ours="spacecraft.json", kind="a Basilisk export")
    try:
        atomic_write_text(stage / "spacecraft.json", json.dumps(document, indent=1) + "\n")
        atomic_write_csv(stage / "thruster_on_times.csv",
                         ["t_s"] + [f"on_{v.name}_s" for v in valves],
                         np.column_stack([t, on_times]), fmt="%.17g")
        atomic_write_csv(stage / "joint_torques.csv",
                         ["t_s"] + [f"tau_{n}_Nm" for n in names],
                         np.column_stack([t, torques]), fmt="%.17g")
        atomic_write_csv(stage / "joint_trajectory.csv",
                         ["t_s"] + [f"q_{n}_rad" for n in names]
                         + [f"qdot_{n}_rad_s" for n in names],
                         np.column_stack([t_ref, state["q"], qdot]), fmt="%.17g")
        shutil.copyfile(REPLAY_SOURCE, stage / "replay.py")
        publish_folder(stage, out)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    return BasiliskExport(folder=out, control_period_s=period, duration_s=len(t) * period,
                          t=t, on_times=on_times, torques=torques, valves=valves)


def BasiliskPython() -> Optional[str]:
    """An interpreter that imports Basilisk: $SPACEBOT_BASILISK_PYTHON, else
    the checkout's .venv-basilisk (`make test` makes it), else this one if it
    has Basilisk; None when there is none."""
    here = Path(__file__).resolve().parents[2] / ".venv-basilisk" / "bin" / "python"
    for python in (os.environ.get("SPACEBOT_BASILISK_PYTHON"), os.fspath(here),
                   sys.executable):
        if python and os.path.isfile(python) and subprocess.run(
                [python, "-c", "import Basilisk.simulation.spacecraft"],
                capture_output=True, check=False,
                env=os.environ | {"MPLBACKEND": "Agg"}).returncode == 0:
            return python
    return None


def RunReplay(folder: "str | os.PathLike", *options: str,
              python: Optional[str] = None) -> dict:
    """Runs an export's replay.py in Basilisk (python: its interpreter,
    default `BasiliskPython`) with replay.py's options; returns its JSON.
    ConfigError when no interpreter has Basilisk or the replay fails."""
    python = python or BasiliskPython()
    if python is None:
        raise ConfigError(
            "no Python with Basilisk found: pip install bsk==2.12.1 in a virtualenv and "
            "set SPACEBOT_BASILISK_PYTHON to its python (make test makes .venv-basilisk)")
    folder = Path(folder)
    # Basilisk imports matplotlib: a backend of this process (a notebook's
    # inline one) may not exist there.
    env = os.environ | {"MPLBACKEND": "Agg"}
    run = subprocess.run([python, os.fspath(folder / "replay.py"), os.fspath(folder),
                          *options], capture_output=True, text=True, check=False, env=env)
    if run.returncode != 0:
        last = (run.stderr.strip().splitlines() or ["(no message)"])[-1]
        raise ConfigError(f"{folder}: the Basilisk replay failed: {last}")
    return json.loads(run.stdout.strip().splitlines()[-1])


def ReadReplayLog(folder: "str | os.PathLike") -> dict:
    """The replay's log (replay_log.csv) as arrays: t [s], the base
    displacement [m] and rotation [rad] from the start, q (M, na) [rad]."""
    path = Path(folder) / "replay_log.csv"
    if not path.is_file():
        raise ConfigError(f"{path}: no replay log (run replay.py first)")
    table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {"t": table[:, 0], "base_displacement_m": table[:, 1],
            "base_rotation_rad": table[:, 2], "q": table[:, 3:]}
