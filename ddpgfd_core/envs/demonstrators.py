"""Scripted demonstrators: one per task, in stages, closed-loop on the measured pose.

A demonstrator reads the measured TCP position, gripper yaw and object positions each step and emits an action in
the agent's own action space (4-D or 5-D), so its episodes can go straight into the agent's replay buffer. The one
privileged thing it uses is :meth:`Task.grasp_point` (where an object can be held and at what yaw), the
"states obtained from the simulator's API" of the paper's section 4.1.

Stages of pick-and-place (and of irregular objects)::

    ABOVE    hover 8 cm over the grasp point, turn the gripper to the grasp yaw (5-D only), fingers open
    DESCEND  lower the TCP onto the grasp point
    GRASP    close the fingers for a few steps
    LIFT     raise the object clear of the table
    CARRY    move the object (not the TCP) to the goal, from above when the goal is on the table
    RELEASE  for a goal on the table: open the fingers and back off upwards; a goal in the air is held, and so
             is an irregular object set down on a goal on the table

Stacking runs the same stages, carrying block A to the spot on top of block B, lining its yaw up with B's (5-D),
releasing it there and backing off. If the object slips out of the fingers on the way, the demonstrator starts
over from ABOVE.
"""

from __future__ import annotations

from enum import Enum

import numpy as np

from ddpgfd_core.envs.kuka_env import MAX_MOVE, MAX_TURN, WORKSPACE_LOW, KukaGoalEnv
from ddpgfd_core.envs.robot import FINGER_OPEN, ROBOT_OBS, YAW_LIMIT, wrap_half_turn
from ddpgfd_core.envs.tasks.base import GraspPoint
from ddpgfd_core.envs.tasks.irregular import IrregularPickAndPlaceTask
from ddpgfd_core.envs.tasks.pick_and_place import CUBE_HALF
from ddpgfd_core.envs.tasks.stack import StackTask

HOVER = 0.08  # m above the grasp point before descending
LIFT = 0.06  # m above the table the object is raised to before carrying
APPROACH = 0.04  # m above a goal on the table (or the top of block B) before lowering onto it
GRASP_STEPS = 4  # control steps with the fingers closing
RELEASE_STEPS = 3  # control steps with the fingers opening
SLIP_DISTANCE = 0.06  # m between the TCP and the object's grasp point that means the object was dropped
POSITION_TOLERANCE = 0.01  # m
YAW_TOLERANCE = 0.06  # rad
PLACE_TOLERANCE = 0.006  # m, horizontal error allowed when lowering block A onto block B
OPEN_GAP = 0.10  # m between the finger pads when open
TIP_DROP_OPEN = 0.03  # m from the TCP down to the finger tips when open
LOWER_SPEED = 0.5  # fraction of the largest step used when lowering an object onto its goal


class Stage(Enum):
    ABOVE = "above"
    DESCEND = "descend"
    GRASP = "grasp"
    LIFT = "lift"
    CARRY = "carry"
    RELEASE = "release"


class ScriptedDemonstrator:
    """A staged pick-and-place / stacking controller for a :class:`~ddpgfd_core.envs.kuka_env.KukaGoalEnv`.

    Call :meth:`reset` after every ``env.reset`` and :meth:`act` with each observation.
    """

    def __init__(self, env: KukaGoalEnv) -> None:
        self.env = env.unwrapped if hasattr(env, "unwrapped") else env
        self.action_dims = self.env.action_dims
        self.stacking = isinstance(self.env.task, StackTask)
        #: Cubes are let go on a goal on the table; irregular objects are set down and held there (released, they
        #: no longer sit in the pose they rested in, and about 3 % of them roll or tip off the goal).
        self.release_on_table = not isinstance(self.env.task, IrregularPickAndPlaceTask)
        self.reset()

    def reset(self) -> None:
        self.stage = Stage.ABOVE
        self._count = 0
        self._grip_offset = np.zeros(3)  # object centre minus TCP, measured when the grasp closed
        self._lowering = False  # CARRY: lowering onto a goal on the table (or onto block B)
        self._settled = 0  # CARRY: consecutive steps with the object on its placing spot

    # ------------------------------------------------------------------------------------------ control
    def _action(self, target: np.ndarray, yaw_target: float, gripper: float, obs: dict[str, np.ndarray]) -> np.ndarray:
        tcp = obs["observation"][ROBOT_OBS["tcp_pos"]].astype(np.float64)
        move = np.clip((target - tcp) / MAX_MOVE, -1.0, 1.0)
        parts = [move]
        if self.action_dims == 5:
            yaw = float(obs["observation"][ROBOT_OBS["yaw"]][0])
            parts.append([np.clip((yaw_target - yaw) / MAX_TURN, -1.0, 1.0)])
        parts.append([gripper])
        return np.concatenate(parts).astype(np.float32)

    @staticmethod
    def _nearest_yaw(yaw: float, yaw_now: float) -> float:
        """The yaw equal to ``yaw`` modulo pi (a parallel gripper's symmetry) that is nearest to ``yaw_now`` within
        the gripper's range."""
        best = yaw_now + float(wrap_half_turn(yaw - yaw_now))
        if abs(best) > YAW_LIMIT:
            best -= np.sign(best) * np.pi
        return best

    def grasp(self) -> GraspPoint:
        """Where this demonstrator holds the object as it lies now: across its narrowest side with 5-D actions, at
        the fixed yaw 0 with 4-D actions."""
        return self.env.task.grasp_point(self.env.sim, yaw=None if self.action_dims == 5 else 0.0)

    def act(self, obs: dict[str, np.ndarray], explore: bool = False) -> np.ndarray:
        """The next action (float32, in [-1, 1]) for observation ``obs``. ``explore`` is ignored (the script is
        deterministic): it lets the demonstrator stand wherever an agent's ``act(obs, explore)`` is called."""
        task = self.env.task
        tcp = obs["observation"][ROBOT_OBS["tcp_pos"]].astype(np.float64)
        yaw_now = float(obs["observation"][ROBOT_OBS["yaw"]][0])
        grasp = self.grasp()
        grasp_yaw = self._nearest_yaw(grasp.yaw, yaw_now) if self.action_dims == 5 else 0.0
        obj = obs["achieved_goal"][:3].astype(np.float64)
        goal = obs["desired_goal"][:3].astype(np.float64)
        if self.stacking:  # aim at block B where it is now, not where it started
            goal = obs["achieved_goal"][3:6].astype(np.float64) + np.array([0.0, 0.0, 2 * CUBE_HALF])
        on_table_goal = task.goal_on_table
        self._count += 1

        if self.stage in (Stage.LIFT, Stage.CARRY) and np.linalg.norm(grasp.position - tcp) > SLIP_DISTANCE:
            self.stage, self._count = Stage.ABOVE, 0  # dropped it: start over

        if self.stage is Stage.ABOVE:
            target = grasp.position + np.array([0.0, 0.0, HOVER])
            yaw_ok = self.action_dims == 4 or abs(grasp_yaw - yaw_now) < YAW_TOLERANCE
            if np.linalg.norm((target - tcp)[:2]) < POSITION_TOLERANCE and abs(target[2] - tcp[2]) < 0.03 and yaw_ok:
                self.stage, self._count = Stage.DESCEND, 0
            return self._action(target, grasp_yaw, 1.0, obs)

        if self.stage is Stage.DESCEND:
            target = grasp.position.copy()
            target[2] = max(target[2], lowest_grasp_height(grasp.width))
            if abs(target[2] - tcp[2]) < 0.004 or self._count > 12:
                self.stage, self._count = Stage.GRASP, 0
            return self._action(target, grasp_yaw, 1.0, obs)

        if self.stage is Stage.GRASP:
            if self._count >= GRASP_STEPS:
                self.stage, self._count = Stage.LIFT, 0
                self._grip_offset = obj - tcp
            return self._action(tcp, yaw_now, -1.0, obs)

        if self.stage is Stage.LIFT:
            lift_to = max(task.rest_height + LIFT, goal[2] + APPROACH if on_table_goal else goal[2])
            target = tcp + np.array([0.0, 0.0, max(lift_to - obj[2], 0.0)])
            if obj[2] > lift_to - 0.015:
                self.stage, self._count = Stage.CARRY, 0
            return self._action(target, yaw_now, -1.0, obs)

        yaw_place = self._place_yaw(yaw_now)
        if self.stage is Stage.CARRY:
            if on_table_goal:
                place = goal + np.array([0.0, 0.0, 0.003 if self.stacking else 0.0])
                horizontal = np.linalg.norm((place - obj)[:2])
                tolerance = PLACE_TOLERANCE if self.stacking else 0.015
                # hysteresis: start lowering when aligned, climb back only when clearly off
                if self._lowering and horizontal > 3 * tolerance:
                    self._lowering = False
                elif not self._lowering and horizontal < tolerance:
                    self._lowering = True
                aim = place if self._lowering else place + np.array([0.0, 0.0, APPROACH])
                target = tcp + (aim - obj)
                settled = self._lowering and horizontal < tolerance and obj[2] - place[2] < 0.006
                self._settled = self._settled + 1 if settled else 0
                if self._settled >= 2 and self.release_on_table:  # on the spot two steps in a row, not swinging
                    self.stage, self._count = Stage.RELEASE, 0
                action = self._action(target, yaw_place, -1.0, obs)
                if self._lowering:
                    action[2] = max(action[2], -LOWER_SPEED)  # lower gently so the object does not swing
                return action
            else:
                target = tcp + (goal - obj)  # a goal in the air: carry there and hold
            return self._action(target, yaw_place, -1.0, obs)

        # RELEASE: open, then back off upwards (slowly at first, not to drag the object) and wait
        if self._count <= RELEASE_STEPS:
            return self._action(tcp, yaw_now, 1.0, obs)
        rise = 0.3 * MAX_MOVE if self._count <= RELEASE_STEPS + 3 else MAX_MOVE
        return self._action(tcp + np.array([0.0, 0.0, rise]), yaw_now, 1.0, obs)

    def _place_yaw(self, yaw_now: float) -> float:
        """Stacking with 5-D actions lines block A's faces up with block B's; otherwise keep the yaw."""
        if self.stacking and self.action_dims == 5:
            task: StackTask = self.env.task  # type: ignore[assignment]
            a_yaw = task.grasp_point(self.env.sim).yaw
            b_yaw = task.base_yaw(self.env.sim)
            turn = (b_yaw - a_yaw + 0.25 * np.pi) % (0.5 * np.pi) - 0.25 * np.pi
            return float(np.clip(yaw_now + turn, -YAW_LIMIT, YAW_LIMIT))
        return yaw_now


def lowest_grasp_height(width: float) -> float:
    """Lowest TCP height (m) from which the fingers can close on an object ``width`` m wide without their tips
    hitting the table: closing swings the tips down by about 4.7 cm per radian of finger travel."""
    travel = FINGER_OPEN * (1.0 - min(width, OPEN_GAP) / OPEN_GAP)  # rad the fingers turn before touching
    return max(WORKSPACE_LOW[2], TIP_DROP_OPEN + 0.047 * travel + 0.002)


def make_demonstrator(env: KukaGoalEnv) -> ScriptedDemonstrator:
    """The scripted demonstrator for ``env``'s task and action space."""
    return ScriptedDemonstrator(env)
