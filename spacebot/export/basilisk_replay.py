"""Replays a spacebot plan in Basilisk (written by `spacebot export --to basilisk`).

    python replay.py [FOLDER] [--open-loop] [--step S] [--no-timing-compensation]
                     [--mass-properties Q1,Q2,...]

Builds the spacecraft of FOLDER/spacecraft.json (default: this file's folder)
in Basilisk -- a rigid hub, the arm as one spinningBodyNDOFStateEffector (one
spinning body per joint), the reaction jets as one thrusterDynamicEffector
(and a fuel tank when they have an Isp) -- plays the commands of
thruster_on_times.csv (an OnTimeRequest message at the start of every
control period) and joint_torques.csv (the motor-torque message, held over
the period), and prints one JSON object:

    max_base_displacement_m  the largest displacement of the base body's centre
                             of mass from its start [m]
    max_base_rotation_rad    the largest rotation of the hub from its start [rad]
    final_joint_angles_rad   the joint angles at the end [rad]
    propellant_kg            the tank's loss (null: the jets have no Isp)

and the same over time in FOLDER/replay_log.csv.  The joints follow
joint_trajectory.csv through the spinning bodies' own spring and damper
(k, c = the servo gains in spacecraft.json, the reference theta and thetaDot
written at the servo's rate): a PD servo on the planned angles added to the
feedforward torques.  --open-loop: feedforward torques only (k = c = 0).
The thrusters' requests are corrected for the way Basilisk's thruster
effector times a pulse (`ValveTiming`; --no-timing-compensation: the
exported on-times as they are).  --step: the integration step [s] (RK4; it
must divide the servo's tick).
--mass-properties Q: only print the system's mass [kg], centre of mass in B
[m] and inertia about it in B [kg m^2] with the arm at Q [rad], as Basilisk
computes them (its SCMassPropsMsg); Q1;Q2;...: a list, one per configuration.

Units SI.  Needs Basilisk (pip install bsk) and NumPy; not spacebot.
"""

import argparse
import csv
import json
import math
import os
import sys

import numpy as np


def _read_csv(path):
    """(header, table) of a CSV with one header row."""
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float).reshape(len(rows) - 1, len(rows[0]))


def _rotation_angle(sigma):
    """The angle [rad] of the rotation of modified Rodrigues parameters sigma."""
    return 4.0 * math.atan(float(np.linalg.norm(sigma)))


def _dcm_from_mrp(sigma):
    """[N B] (B components to N components) of the MRP sigma = sigma_BN."""
    s = np.asarray(sigma, dtype=float)
    s2 = s @ s
    S = np.array([[0, -s[2], s[1]], [s[2], 0, -s[0]], [-s[1], s[0], 0]])
    BN = np.eye(3) + (8 * S @ S - 4 * (1 - s2) * S) / (1 + s2) ** 2
    return BN.T


class Replay:
    """The Basilisk simulation of one export."""

    def __init__(self, folder, open_loop=False, step_s=None, theta=None,
                 compensate=True):
        from Basilisk.architecture import messaging
        from Basilisk.simulation import (
            fuelTank,
            spacecraft,
            spinningBodyNDOFStateEffector,
            thrusterDynamicEffector,
        )
        from Basilisk.utilities import SimulationBaseClass, macros

        self.folder = folder
        self.open_loop, self.compensate = open_loop, compensate
        with open(os.path.join(folder, "spacecraft.json"), encoding="utf-8") as f:
            self.sc = sc = json.load(f)
        replay = sc["replay"]
        self.dt = float(step_s or replay["integration_step_s"])
        self.servo_hz = float(replay["joint_servo"]["rate_hz"])
        self.macros, self.messaging = macros, messaging
        self.sim = sim = SimulationBaseClass.SimBaseClass()
        process = sim.CreateNewProcess("replay")
        process.addTask(sim.CreateNewTask("dynamics", macros.sec2nano(self.dt)))

        # The hub (a tank's propellant, at the hub's centre of mass, is taken
        # out of the hub's mass and inertia: the total is the plant's).
        hub = sc["hub"]
        tank_config = replay.get("tank")
        m_hub = hub["mHub_kg"]
        I_hub = np.array(hub["IHubPntBc_B_kgm2"])
        if tank_config:
            m_prop, radius = tank_config["propellant_kg"], tank_config["radius_m"]
            m_hub -= m_prop
            I_hub = I_hub - 0.4 * m_prop * radius**2 * np.eye(3)
        self.spacecraft = craft = spacecraft.Spacecraft()
        craft.ModelTag = "spacebot"
        craft.hub.mHub = m_hub
        craft.hub.r_BcB_B = [[x] for x in hub["r_BcB_B_m"]]
        craft.hub.IHubPntBc_B = I_hub.tolist()
        # The system's centre of mass C starts at N's origin, at rest, B
        # aligned with N (the replay reports motion from the start).
        craft.hub.r_CN_NInit = [[0.0], [0.0], [0.0]]
        craft.hub.v_CN_NInit = [[0.0], [0.0], [0.0]]
        craft.hub.sigma_BNInit = [[0.0], [0.0], [0.0]]
        craft.hub.omega_BN_BInit = [[0.0], [0.0], [0.0]]
        theta0 = [j["theta_init_rad"] for j in sc["joints"]] if theta is None else theta
        self.theta0 = np.asarray(theta0, dtype=float)
        # Priorities: the actuators (higher: first) read their commands of a
        # step before the spacecraft integrates it; the other way round,
        # every pulse would start a step late (measured: one 0.1 ms step lost
        # a pulse, 2 % of a jet's impulse on the reference plan).
        sim.AddModelToTask("dynamics", craft, 10)

        # The arm: one spinning body per joint, parent first.
        self.arm = arm = spinningBodyNDOFStateEffector.SpinningBodyNDOFStateEffector()
        arm.ModelTag = "arm"
        servo = replay["joint_servo"]
        kp = 0.0 if open_loop else float(servo["kp_Nm_rad"])
        kd = 0.0 if open_loop else float(servo["kd_Nms_rad"])
        for joint, th0 in zip(sc["joints"], self.theta0):
            body = spinningBodyNDOFStateEffector.SpinningBody()
            # Basilisk's spinning body needs a positive mass and inertia: a
            # massless link (a turret that only carries the next joint) gets
            # 1e-12 kg and 1e-12 kg m^2 (far below what the replay measures).
            body.setMass(max(joint["mass_kg"], 1e-12))
            inertia = np.array(joint["ISPntSc_S_kgm2"])
            if np.linalg.eigvalsh(inertia).min() <= 0:
                inertia = inertia + 1e-12 * np.eye(3)
            body.setISPntSc_S(inertia.tolist())
            body.setDCM_S0P(joint["dcm_S0P"])
            body.setR_SP_P([[x] for x in joint["r_SP_P_m"]])
            body.setR_ScS_S([[x] for x in joint["r_ScS_S_m"]])
            body.setSHat_S([[x] for x in joint["sHat_S"]])
            body.setThetaInit(float(th0))
            body.setThetaDotInit(float(joint["thetaDot_init_rad_s"]))
            body.setK(kp)  # the servo (see Run)
            body.setC(kd)
            arm.addSpinningBody(body)
        craft.addStateEffector(arm)
        sim.AddModelToTask("dynamics", arm, 11)
        na = len(sc["joints"])
        self.torque_msg = messaging.ArrayMotorTorqueMsg()
        arm.motorTorqueInMsg.subscribeTo(self.torque_msg)
        self.reference_msgs = []
        for i in range(na):
            msg = messaging.HingedRigidBodyMsg()
            arm.spinningBodyRefInMsgs[i].subscribeTo(msg)
            self.reference_msgs.append(msg)

        # The thrusters (and their tank).
        self.thrusters = thrusters = thrusterDynamicEffector.ThrusterDynamicEffector()
        thrusters.ModelTag = "rcs"
        for spec in sc["thrusters"]:
            config = thrusterDynamicEffector.THRSimConfig()
            config.thrLoc_B = [[x] for x in spec["r_TB_B_m"]]
            config.thrDir_B = [[x] for x in spec["tHat_B"]]
            config.MaxThrust = float(spec["max_thrust_N"])
            config.steadyIsp = float(spec["isp_s"] or 0.0)
            config.MinOnTime = float(spec["min_on_time_s"])
            config.label = spec["name"]
            thrusters.addThruster(config)
        craft.addDynamicEffector(thrusters)
        sim.AddModelToTask("dynamics", thrusters, 12)
        self.on_time_msg = messaging.THRArrayOnTimeCmdMsg()
        thrusters.cmdsInMsg.subscribeTo(self.on_time_msg)
        self.tank = None
        if tank_config:
            self.tank = tank = fuelTank.FuelTank()
            model = fuelTank.FuelTankModelConstantVolume()
            model.propMassInit = float(tank_config["propellant_kg"])
            model.r_TcT_TInit = [[0.0], [0.0], [0.0]]
            model.radiusTankInit = float(tank_config["radius_m"])
            tank.setTankModel(model)
            tank.r_TB_B = [[x] for x in hub["r_BcB_B_m"]]
            tank.nameOfMassState = "propellantMass"
            tank.addThrusterSet(thrusters)
            craft.addStateEffector(tank)
            sim.AddModelToTask("dynamics", tank, 11)

    def MassProperties(self):
        """The system's mass properties at the arm's start, as Basilisk's
        spacecraft sums them (mass [kg], c_B [m], inertia about C in B)."""
        # Initialised, the spacecraft's mass message reports the mass, c_B and
        # the inertia about B's origin at t = 0.
        self.sim.InitializeSimulation()
        msg = self.spacecraft.scMassOutMsg.read()
        mass = float(msg.massSC)
        c_B = np.array(msg.c_B, dtype=float).reshape(3)
        I_B = np.array(msg.ISC_PntB_B, dtype=float).reshape(3, 3)
        # About C: I_C = I_B - m (|c|^2 E - c c^T).
        I_C = I_B - mass * (c_B @ c_B * np.eye(3) - np.outer(c_B, c_B))
        return {"mass_kg": mass, "com_B_m": c_B.tolist(),
                "inertia_about_com_B_kgm2": I_C.tolist()}

    def Run(self):
        """Plays the commands; returns the summary (the module docstring)."""
        macros, messaging, sim = self.macros, self.messaging, self.sim
        folder, sc = self.folder, self.sc
        files = sc["files"]
        _, on_table = _read_csv(os.path.join(folder, files["thruster_on_times"]))
        _, tau_table = _read_csv(os.path.join(folder, files["joint_torques"]))
        _, ref_table = _read_csv(os.path.join(folder, files["joint_trajectory"]))
        na = len(sc["joints"])
        period = float(sc["replay"]["control_period_s"])
        steps_per_period = int(round(period / self.dt))
        if abs(steps_per_period * self.dt - period) > 1e-9 * period:
            raise SystemExit(f"replay: the step {self.dt} s does not divide the control "
                             f"period {period} s")
        t_ref, q_ref, qd_ref = ref_table[:, 0], ref_table[:, 1:1 + na], \
            ref_table[:, 1 + na:1 + 2 * na]
        sim.InitializeSimulation()
        craft, arm = self.spacecraft, self.arm
        base_com_B = np.asarray(sc["hub"]["base_com_B_m"], dtype=float)

        def base_state():
            state = craft.scStateOutMsg.read()
            sigma = np.array(state.sigma_BN, dtype=float).reshape(3)
            r_B = np.array(state.r_BN_N, dtype=float).reshape(3)
            return r_B + _dcm_from_mrp(sigma) @ base_com_B, sigma

        theta_state = craft.dynManager.getStateObject(arm.getNameOfThetaState())
        theta_dot_state = craft.dynManager.getStateObject(arm.getNameOfThetaDotState())

        def joints():
            return (np.array(theta_state.getState(), dtype=float).reshape(na),
                    np.array(theta_dot_state.getState(), dtype=float).reshape(na))

        mass_state = None if self.tank is None else craft.dynManager.getStateObject(
            self.tank.nameOfMassState)

        def propellant():
            """The propellant in the tank [kg] (None: no tank)."""
            if mass_state is None:
                return None
            return float(np.asarray(mass_state.getState(), dtype=float).reshape(-1)[0])

        timing = ValveTiming(self.dt, period,
                             [th["min_on_time_s"] for th in sc["thrusters"]])
        start_com, _ = base_state()
        start_fuel = propellant()
        log = []
        max_disp = max_rot = 0.0
        now = 0
        # The joint servo: the spinning bodies' own spring and damper (k, c:
        # the servo's gains) pull each joint towards a reference angle and
        # rate, written every tick of servo_hz as the planned angle's cubic
        # Hermite interpolant and its derivative at the middle of the tick (so
        # that the held reference is right on average over it).  Inside the
        # dynamics the PD is continuous in the joints' state: stable for stiff
        # gains on light links, where a PD sampled at 1 kHz is not (the 7-DOF
        # arm's wrist: kd / I = 40 / 0.0024 1/s).  The base is sampled every
        # tick.
        ticks_per_period = int(round(period * self.servo_hz))
        steps_per_tick = steps_per_period // ticks_per_period
        if steps_per_tick * ticks_per_period != steps_per_period:
            raise SystemExit(f"replay: the servo rate {self.servo_hz} Hz does not divide "
                             f"the control period into whole steps of {self.dt} s")
        tick_s = steps_per_tick * self.dt
        tick_ns = macros.sec2nano(self.dt) * steps_per_tick
        t_mid = (np.arange(len(on_table) * ticks_per_period) + 0.5) * tick_s
        q_want, qd_want = _Hermite(t_mid, t_ref, q_ref, qd_ref)
        tick = 0
        for on_row, tau_row in zip(on_table, tau_table):
            cmd = messaging.THRArrayOnTimeCmdMsgPayload()
            on_times = timing.Requests(on_row[1:]) if self.compensate else on_row[1:]
            cmd.OnTimeRequest = [float(x) for x in on_times]
            # Written with the current time: an unstamped message reads as
            # stale and the thrusters ignore it.
            self.on_time_msg.write(cmd, sim.TotalSim.CurrentNanos)
            torque = messaging.ArrayMotorTorqueMsgPayload()
            torque.motorTorque = [float(x) for x in tau_row[1:]]
            self.torque_msg.write(torque, sim.TotalSim.CurrentNanos)
            for _ in range(ticks_per_period):
                if not self.open_loop:
                    for i, msg in enumerate(self.reference_msgs):
                        ref = messaging.HingedRigidBodyMsgPayload()
                        ref.theta = float(q_want[tick, i])
                        ref.thetaDot = float(qd_want[tick, i])
                        msg.write(ref, sim.TotalSim.CurrentNanos)
                now += tick_ns
                tick += 1
                sim.ConfigureStopTime(now)
                sim.ExecuteSimulation()
                com, sigma = base_state()
                disp = float(np.linalg.norm(com - start_com))
                rot = _rotation_angle(sigma)  # from the start (sigma = 0 there)
                max_disp, max_rot = max(max_disp, disp), max(max_rot, rot)
            log.append([now * 1e-9, disp, rot] + joints()[0].tolist())
        fuel = propellant()
        with open(os.path.join(folder, "replay_log.csv"), "w", newline="",
                  encoding="utf-8") as f:
            writer = csv.writer(f)
            writer.writerow(["t_s", "base_displacement_m", "base_rotation_rad"]
                            + [f"q_{j['name']}_rad" for j in sc["joints"]])
            writer.writerows(log)
        return {
            "max_base_displacement_m": max_disp,
            "max_base_rotation_rad": max_rot,
            "final_joint_angles_rad": log[-1][3:],
            "propellant_kg": None if fuel is None else start_fuel - fuel,
            "simulated_time_s": now * 1e-9,
            "integration_step_s": self.dt,
            "joint_servo": not self.open_loop,
            "valve_timing_compensation": self.compensate,
        }


class ValveTiming:
    """The on-time requests that make Basilisk's thruster effector deliver
    the exported ones.

    The effector switches a valve by the integration stage: it fires at
    every Runge-Kutta stage whose time is within its on-time (the start
    stage included), so with RK4 (stages at 0, h/2, h/2, h of a step, weights
    1/6, 1/3, 1/3, 1/6) a pulse that starts on a step boundary delivers
    k h + h/6 for a request in [k h, k h + h/2) and k h + 5 h/6 in
    [k h + h/2, (k + 1) h), and a whole control period for a request of one:
    an error of up to h/3 a pulse, which, summed over hundreds of pulses of
    opposed jets, is what moves the base of a well balanced plan (measured on
    the reference plan at h = 0.1 ms: 12 % more base displacement).  Each
    period, per valve, this asks for the request whose delivered on-time is
    nearest to the exported one plus what earlier periods missed (error
    feedback), so over the motion every valve delivers its exported on-time
    to within h/3, its pulses each within h/3 of theirs.
    """

    def __init__(self, step_s, period_s, min_on_time_s):
        self.h, self.T = step_s, period_s
        self.min_on = np.asarray(min_on_time_s, dtype=float)
        self.missed = np.zeros(len(self.min_on))

    def Requests(self, on_times):
        """The requests [s] of one period's exported on-times [s]."""
        h, T = self.h, self.T
        out = np.zeros(len(on_times))
        for j, wanted in enumerate(np.asarray(on_times, dtype=float)):
            if wanted <= 0.0:
                continue  # a valve the plan keeps shut stays shut
            goal = wanted + self.missed[j]
            k = math.floor(goal / h)
            candidates = [(T, T)]  # (request, delivered)
            for kk in (k - 1, k, k + 1):
                for request, delivered in ((kk * h, kk * h + h / 6),
                                           (kk * h + h / 2, kk * h + 5 * h / 6)):
                    if self.min_on[j] <= request < T and request > 0:
                        candidates.append((request, delivered))
            request, delivered = min(candidates, key=lambda c: abs(c[1] - goal))
            out[j] = request
            self.missed[j] = goal - delivered
        return out


def _Hermite(t, ts, q, qd):
    """The cubic Hermite interpolant of samples (ts (m,), q (m, n), qd (m, n))
    and its derivative at times t (k,): two (k, n) arrays (held at the ends)."""
    t = np.clip(t, ts[0], ts[-1])
    i = np.clip(np.searchsorted(ts, t, side="right") - 1, 0, len(ts) - 2)
    h = (ts[i + 1] - ts[i])[:, None]
    u = ((t - ts[i]) / h[:, 0])[:, None]
    q0, q1, d0, d1 = q[i], q[i + 1], qd[i] * h, qd[i + 1] * h
    value = ((2 * u**3 - 3 * u**2 + 1) * q0 + (u**3 - 2 * u**2 + u) * d0
             + (-2 * u**3 + 3 * u**2) * q1 + (u**3 - u**2) * d1)
    slope = ((6 * u**2 - 6 * u) * q0 + (3 * u**2 - 4 * u + 1) * d0
             + (-6 * u**2 + 6 * u) * q1 + (3 * u**2 - 2 * u) * d1) / h
    return value, slope


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", nargs="?", default=os.path.dirname(
        os.path.abspath(__file__)))
    parser.add_argument("--open-loop", action="store_true",
                        help="feedforward torques only (no joint servo)")
    parser.add_argument("--no-timing-compensation", action="store_true",
                        help="request the exported on-times as they are (see ValveTiming)")
    parser.add_argument("--step", type=float, default=None,
                        help="integration step [s] (default: spacecraft.json's)")
    parser.add_argument("--mass-properties", default=None, metavar="Q1,Q2,...",
                        help="print the mass properties at these joint angles [rad] "
                        "(several configurations: separated by ';', a JSON list)")
    args = parser.parse_args(argv)
    try:
        return _Main(args)
    except (OSError, ValueError, KeyError) as e:  # one line, no traceback
        print(f"replay: error: {type(e).__name__}: {' '.join(str(e).split())}",
              file=sys.stderr)
        return 2


def _Main(args) -> int:
    if not os.path.isfile(os.path.join(args.folder, "spacecraft.json")):
        raise FileNotFoundError(f"{args.folder}: no spacecraft.json (not an export)")
    if args.step is not None and not (math.isfinite(args.step) and args.step > 0):
        raise ValueError(f"--step must be a positive number of seconds, got {args.step!r}")
    if args.mass_properties is not None:
        with open(os.path.join(args.folder, "spacecraft.json"), encoding="utf-8") as f:
            na = len(json.load(f)["joints"])
        configurations = [[float(x) for x in text.split(",")]
                          for text in args.mass_properties.split(";")]
        for q in configurations:
            if len(q) != na:
                raise ValueError(f"--mass-properties: {len(q)} joint angles given, the "
                                 f"arm has {na}")
        found = [Replay(args.folder, theta=theta).MassProperties()
                 for theta in configurations]
        print(json.dumps(found[0] if len(found) == 1 else found))
        return 0
    replay = Replay(args.folder, open_loop=args.open_loop,
                    step_s=args.step, compensate=not args.no_timing_compensation)
    print(json.dumps(replay.Run()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
