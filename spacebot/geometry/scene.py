"""The robot's shapes in a Drake SceneGraph, for clearance queries and pictures.

The planning plant (`spacebot.system.model.MakeSpaceRobot`) has no SceneGraph:
its models' `<collision>` and `<visual>` shapes are not loaded there.
`RobotScene` parses the same system (and payload) into a plant registered with
a SceneGraph, keeps one context, and answers, for arm angles q (the base at the
identity pose: every checked pair is the arm or payload against the spacecraft,
or two arm bodies, so only the arm's angles matter in every mode):

- `Distances(q)`: the signed distance [m] of every pair of collision shapes
  that SceneGraph does not filter (Drake filters bodies joined by a joint, the
  payload and the link that holds it, and the models' own filter groups),
  from `QueryObject.ComputeSignedDistancePairwiseClosestPoints`;
- `ShapePoses(q)`: every shape and its pose in B, for the pictures.

It also bounds how fast each pair's distance can change with the joints
(`Evaluate`'s radii, `fixed_radii`): for the sampling bound of
`spacebot.geometry.clearance`.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Optional

import numpy as np
from pydrake.geometry import Box, Capsule, Cylinder, Ellipsoid, Role, Sphere
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import DiagramBuilder

from spacebot.core.errors import ConfigError
from spacebot.system.model import AddSpaceRobot, SpaceRobot

DISTANCE_ERROR_M = 1e-3
"""How far Drake's signed distance may be off for a pair with a box, cylinder
or ellipsoid in it [m] (an iterative GJK/EPA query; sphere and capsule pairs
are closed forms): rolling the paper's link1 about the bus's own axis, which
leaves the true distance unchanged, moved the reported one by up to 0.71 mm.
The certified clearance subtracts it (`pair_error`)."""

EXACT_KINDS = ("sphere", "capsule")
"""Shapes whose pairs Drake measures in closed form."""

HOLD_TOLERANCE_M = 1e-4
"""How far the payload's shape may reach into the last link's shapes other than
the one that holds it (the one that reaches E) [m]: Drake's distances between
cylinders and capsules are iterative, measured good to 2e-5 m
(tests/test_clearance.py); a payload that touches the link is held, not
refused."""


@dataclasses.dataclass(frozen=True)
class Shape:
    """A collision shape: its name (the model's, without the model's scope),
    its body's name, its kind and sizes (box (x, y, z); sphere (r,);
    cylinder and capsule (r, length); ellipsoid (a, b, c)) [m]."""

    name: str
    body: str
    kind: str
    size: tuple


def _shape(shape) -> tuple[str, tuple]:
    if isinstance(shape, Box):
        return "box", (shape.width(), shape.depth(), shape.height())
    if isinstance(shape, Sphere):
        return "sphere", (shape.radius(),)
    if isinstance(shape, Cylinder):
        return "cylinder", (shape.radius(), shape.length())
    if isinstance(shape, Capsule):
        return "capsule", (shape.radius(), shape.length())
    if isinstance(shape, Ellipsoid):
        return "ellipsoid", (shape.a(), shape.b(), shape.c())
    raise ValueError(type(shape).__name__)


def BoundingRadius(kind: str, size: tuple) -> float:
    """The radius of the smallest sphere about a shape's centre that holds it [m]."""
    if kind == "box":
        return 0.5 * float(np.linalg.norm(size))
    if kind in ("sphere",):
        return float(size[0])
    if kind == "cylinder":
        return float(np.hypot(size[0], 0.5 * size[1]))
    if kind == "capsule":
        return float(size[0] + 0.5 * size[1])
    return float(max(size))  # ellipsoid


class RobotScene:
    """A robot's collision shapes in a SceneGraph (see the module docstring).

    shapes: every collision shape; pairs: (i, j) indices into shapes of the
    pairs checked; pair_names: their names; pair_error (P,): how far Drake's
    distance of each may be off (`DISTANCE_ERROR_M`).  For the sampling bound of
    `spacebot.geometry.clearance`: `Evaluate` (distances and the shapes'
    radii about the joints' axes), fixed_radii, moves, moves_a, moves_b.
    """

    def __init__(self, robot: SpaceRobot):
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
        self.robot = AddSpaceRobot(plant, robot.system, payload=robot.payload)
        self.plant, self.scene_graph = plant, scene_graph
        self.diagram = builder.Build()
        self._context = self.diagram.CreateDefaultContext()
        self._plant_context = plant.GetMyContextFromRoot(self._context)
        self._sg_context = scene_graph.GetMyContextFromRoot(self._context)
        self._q = self.robot.FullPositions(np.zeros(self.robot.num_arm_joints))
        inspector = scene_graph.model_inspector()
        self._ids = list(inspector.GetAllGeometryIds(Role.kProximity))
        shapes = []
        for gid in self._ids:
            body = plant.GetBodyFromFrameId(inspector.GetFrameId(gid))
            try:
                kind, size = _shape(inspector.GetShape(gid))
            except ValueError as e:
                raise ConfigError(
                    f"{self.robot.system_file}: collision shape "
                    f"{inspector.GetName(gid)!r} is a {e}: clearance handles box, "
                    "sphere, cylinder, capsule and ellipsoid") from None
            shapes.append(Shape(inspector.GetName(gid).split("::")[-1], body.name(),
                                kind, tuple(float(x) for x in size)))
        self.shapes = shapes
        payload = robot.payload
        if payload is not None and payload.shape is not None and sum(
                s.name == payload.name for s in shapes) > 1:
            raise ConfigError(
                f"payload.name {payload.name!r} is the name of a shape of the model "
                f"{self.robot.config.model}: give the payload another")
        self._index = {gid: i for i, gid in enumerate(self._ids)}
        pairs = sorted(
            tuple(sorted((self._index[r.id_A], self._index[r.id_B])))
            for r in self._Query().ComputeSignedDistancePairwiseClosestPoints(np.inf))
        self.pairs = pairs
        self.pair_names = [(shapes[i].name, shapes[j].name) for i, j in pairs]
        # How far each pair's reported distance may be off (DISTANCE_ERROR_M).
        self.pair_error = np.array([
            0.0 if shapes[i].kind in EXACT_KINDS and shapes[j].kind in EXACT_KINDS
            else DISTANCE_ERROR_M for i, j in pairs])
        if pairs:  # else nothing is checked (`has_shapes`)
            self._Setup()

    @property
    def has_shapes(self) -> bool:
        return bool(self.pairs)

    def _Query(self, q_arm: Optional[np.ndarray] = None):
        if q_arm is not None:
            self._q[self.robot.arm_q_indices] = q_arm
            self.plant.SetPositions(self._plant_context, self._q)
        return self.scene_graph.get_query_output_port().Eval(self._sg_context)

    @functools.cached_property
    def _pair_row(self) -> dict:
        rows = {}
        for p, (i, j) in enumerate(self.pairs):
            rows[(i, j)] = rows[(j, i)] = p
        return rows

    def ShapePoses(self, q_arm: np.ndarray) -> list[tuple[Shape, np.ndarray]]:
        """Every shape with its pose X_BG (4x4) at arm angles q_arm."""
        query = self._Query(q_arm)
        return [(shape, query.GetPoseInWorld(gid).GetAsMatrix4())
                for shape, gid in zip(self.shapes, self._ids)]

    def ClosestPoints(self, q_arm: np.ndarray, pair: int) -> tuple[np.ndarray, np.ndarray]:
        """The closest points p_BA, p_BB (3,) of pair at arm angles q_arm."""
        i, j = self.pairs[pair]
        query = self._Query(q_arm)
        r = query.ComputeSignedDistancePairClosestPoints(self._ids[i], self._ids[j])
        X_A = query.GetPoseInWorld(r.id_A)
        X_B = query.GetPoseInWorld(r.id_B)
        return X_A.multiply(r.p_ACa), X_B.multiply(r.p_BCb)

    def HeldPayloadOverlap(self, q_arm: np.ndarray) -> Optional[tuple[str, float]]:
        """Where the payload's shape reaches into a shape of the link that
        holds it, other than the one at the end effector (the tool, which
        holds it): (that shape's name, depth [m]), or None.  That pair is
        rigid, so Drake does not check it along the motion."""
        body = self.robot.payload_body
        if body is None:
            return None
        query = self._Query(q_arm)
        mine = [k for k, s in enumerate(self.shapes) if s.body == body.name()]
        if not mine:
            return None
        holder = self.robot.end_effector_frame.body().name()
        p_BE = self.plant.CalcPointsPositions(
            self._plant_context, self.robot.end_effector_frame, np.zeros(3),
            self.plant.world_frame()).ravel()
        at_E = {self._ids[k] for k, s in enumerate(self.shapes) if s.body == holder
                and _ContainsPoint(query, self._ids[k], p_BE)}
        worst = None
        for k, s in enumerate(self.shapes):
            if s.body != holder or self._ids[k] in at_E:
                continue
            for m in mine:
                d = query.ComputeSignedDistancePairClosestPoints(
                    self._ids[m], self._ids[k]).distance
                if d < -HOLD_TOLERANCE_M and (worst is None or d < worst[1]):
                    worst = (s.name, d)
        return None if worst is None else (worst[0], -worst[1])

    def _Setup(self) -> None:
        """The fixed data of the sampling bound (see `Evaluate`): each shape's
        key points in its frame and pad, each joint's axis, the shapes each
        joint moves, and `fixed_radii` (na, n): a bound, true at every
        configuration, on the distance from joint i's axis of any point of
        shape k that joint i moves (0 where it does not move it): the joint
        origins' distances along the chain from joint i to the shape's body,
        plus the shape's centre's from the body's last joint, plus its
        bounding radius (the triangle inequality; the distances between
        consecutive revolute joints' origins are constant)."""
        plant, robot = self.plant, self.robot
        context = self._plant_context
        query = self._Query(np.zeros(robot.num_arm_joints))
        joints = robot.arm_joints
        self._joint_frames = [joint.frame_on_child() for joint in joints]
        self._joint_axes = [np.asarray(joint.revolute_axis()) for joint in joints]
        origins = [frame.CalcPoseInWorld(context).translation()
                   for frame in self._joint_frames]
        moved = [set(int(b) for b in plant.GetBodiesKinematicallyAffectedBy(
            [joint.index()])) for joint in joints]
        na, n = len(joints), len(self.shapes)
        # outboard[i, j]: joint j is farther out along the chain than joint i.
        self.outboard = np.array([[j != i and int(joints[j].child_body().index()) in
                                   moved[i] for j in range(na)] for i in range(na)])
        self.moves = np.zeros((na, n), bool)
        self.fixed_radii = np.zeros((na, n))
        inspector = self.scene_graph.model_inspector()
        for k, gid in enumerate(self._ids):
            body = plant.GetBodyFromFrameId(inspector.GetFrameId(gid))
            chain = [i for i in range(na) if int(body.index()) in moved[i]]
            self.moves[chain, k] = True
            if not chain:
                continue
            center = query.GetPoseInWorld(gid).translation()
            shape = self.shapes[k]
            reach = (np.linalg.norm(center - origins[chain[-1]])
                     + BoundingRadius(shape.kind, shape.size))
            for n_ in range(len(chain) - 1, -1, -1):
                if n_ < len(chain) - 1:
                    reach += np.linalg.norm(origins[chain[n_ + 1]] - origins[chain[n_]])
                self.fixed_radii[chain[n_], k] = reach
        keys = [_KeyPoints(s.kind, s.size) for s in self.shapes]
        # The shapes that some joint moves, their key points and pads, and
        # where each one's points start in the concatenation.
        self._moving = np.flatnonzero(self.moves.any(axis=0))
        self._pads = np.array([keys[k][1] for k in self._moving])
        self._starts = np.cumsum([0] + [len(keys[k][0]) for k in self._moving[:-1]])
        self._stacked = np.concatenate([keys[k][0] for k in self._moving])
        # Which moving shape each key point belongs to (index into _moving).
        self._owner = np.repeat(np.arange(len(self._moving)),
                                [len(keys[k][0]) for k in self._moving])
        self._axes = np.array(self._joint_axes)
        # A pair's shapes a and b: the joints that move one but not the other
        # (a joint that moves both moves them together).
        a = np.array([i for i, _ in self.pairs], int)
        b = np.array([j for _, j in self.pairs], int)
        self.pair_a, self.pair_b = a, b
        self.moves_a = self.moves[:, a] & ~self.moves[:, b]
        self.moves_b = self.moves[:, b] & ~self.moves[:, a]

    def Distances(self, Q: np.ndarray) -> np.ndarray:
        """At arm angles Q (K, na): every pair's signed distance (K, P) [m]
        (`Evaluate` without the radii)."""
        Q = np.atleast_2d(Q)
        distances = np.empty((len(Q), len(self.pairs)))
        index, row = self._index, self._pair_row
        for n, q_arm in enumerate(Q):
            out = distances[n]
            for r in self._Query(q_arm).ComputeSignedDistancePairwiseClosestPoints(np.inf):
                out[row[(index[r.id_A], index[r.id_B])]] = r.distance
        return distances

    def DistanceGradients(self, q_arm: np.ndarray, pairs: np.ndarray
                          ) -> tuple[np.ndarray, np.ndarray]:
        """At arm angles q_arm (na,): the signed distances (M,) [m] of the pairs
        (indices into `pairs`) and their gradients in the arm's angles (M, na)
        [m/rad]: d d / d q = n . (J_Ca - J_Cb), the witness points' Jacobians
        along the normal from B to A (Drake's `SignedDistancePair`)."""
        query = self._Query(q_arm)
        inspector = query.inspector()
        plant, context = self.plant, self._plant_context
        world = plant.world_frame()
        columns = self.robot.arm_v_indices
        distances = np.empty(len(pairs))
        gradients = np.empty((len(pairs), len(columns)))
        for m, p in enumerate(pairs):
            i, j = self.pairs[int(p)]
            r = query.ComputeSignedDistancePairClosestPoints(self._ids[i], self._ids[j])
            jacobians = []
            for gid, p_GC in ((r.id_A, r.p_ACa), (r.id_B, r.p_BCb)):
                body = plant.GetBodyFromFrameId(inspector.GetFrameId(gid))
                p_BoC = inspector.GetPoseInFrame(gid).multiply(p_GC)
                jacobians.append(plant.CalcJacobianTranslationalVelocity(
                    context, JacobianWrtVariable.kV, body.body_frame(), p_BoC, world,
                    world)[:, columns])
            distances[m] = r.distance
            gradients[m] = r.nhat_BA_W @ (jacobians[0] - jacobians[1])
        return distances, gradients

    def Evaluate(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """At arm angles Q (K, na): every pair's signed distance (K, P) [m],
        and radii (K, na, n): the farthest point of each shape from each
        joint's axis (0 where the joint does not move it) [m]."""
        Q = np.atleast_2d(Q)
        K, na = len(Q), len(self._joint_frames)
        distances = np.empty((K, len(self.pairs)))
        frames = np.empty((K, na, 3, 4))
        poses = np.empty((K, len(self._moving), 3, 4))
        index, row = self._index, self._pair_row
        context = self._plant_context
        moving_ids = [self._ids[k] for k in self._moving]
        for n, q_arm in enumerate(Q):
            query = self._Query(q_arm)
            out = distances[n]
            for r in query.ComputeSignedDistancePairwiseClosestPoints(np.inf):
                out[row[(index[r.id_A], index[r.id_B])]] = r.distance
            for i, frame in enumerate(self._joint_frames):
                frames[n, i] = frame.CalcPoseInWorld(context).GetAsMatrix34()
            for m, gid in enumerate(moving_ids):
                poses[n, m] = query.GetPoseInWorld(gid).GetAsMatrix34()
        origins = frames[:, :, :, 3]
        axes = np.einsum("kiab,ib->kia", frames[:, :, :, :3], self._axes)
        # The key points in B (K, M, 3).
        owned = poses[:, self._owner]
        points = (np.einsum("kmab,mb->kma", owned[:, :, :, :3], self._stacked)
                  + owned[:, :, :, 3])
        v = points[:, None, :, :] - origins[:, :, None, :]  # (K, na, M, 3)
        along = np.einsum("kimc,kic->kim", v, axes)
        off_axis = np.sqrt(np.maximum(np.einsum("kimc,kimc->kim", v, v) - along**2, 0.0))
        radii = np.zeros((K, na, len(self.shapes)))
        radii[:, :, self._moving] = ((np.maximum.reduceat(off_axis, self._starts, axis=2)
                                      + self._pads) * self.moves[:, self._moving])
        return distances, radii

def _KeyPoints(kind: str, size: tuple) -> tuple[np.ndarray, float]:
    """Points of a shape (in its frame) and a pad such that every point of the
    shape is within pad of their convex hull: a point's distance from a line
    is convex, so its largest over the shape is at most the key points'
    largest plus pad."""
    if kind == "box":
        corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
        return 0.5 * corners * np.array(size), 0.0
    if kind in ("cylinder", "capsule"):
        half = 0.5 * size[1]
        return np.array([[0.0, 0.0, -half], [0.0, 0.0, half]]), float(size[0])
    if kind == "sphere":
        return np.zeros((1, 3)), float(size[0])
    return np.zeros((1, 3)), float(max(size))  # ellipsoid


def _ContainsPoint(query, gid, p_W: np.ndarray) -> bool:
    """True when point p_W is in (or on) the shape gid."""
    for r in query.ComputeSignedDistanceToPoint(p_W, threshold=1e-6):
        if r.id_G == gid and r.distance <= 1e-6:
            return True
    return False
