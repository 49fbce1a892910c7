"""Turni-v0: a Khepera-like differential-drive robot in a walled square arena, simulated with pymunk.

Top-down 2D, SI units. The robot is a round body; its two wheels are not simulated as bodies: the ground
contact (traction of the motors and the grip that stops sideways sliding) is pymunk's top-down friction
idiom (``examples/tank.py``): a kinematic control body tied to the robot by a ``PivotJoint`` and a
``GearJoint`` with ``max_bias = 0`` (pure velocity constraints) and ``max_force`` = the motor force budget.
The control body moves as the commanded wheel speeds want the robot to move; the joints pull the robot
along with limited force, so the measured wheel speeds lag the commands slightly and fall when the
robot pushes against a wall.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
import pymunk
from gymnasium import spaces

from turni_env.arenas import ArenaGeometry, arena_geometry, clearance
from turni_env.ir import ROBOT_GROUP
from turni_env.linear import MOTOR_LIMIT, make_params, motor_commands
from turni_env.noise import NoiseParams, NoiseStream
from turni_env.render import ArenaPainter

BODY_RADIUS = 0.035  # m: Khepera, about 70 mm diameter
WHEEL_BASE = 0.053  # m: distance between the wheels' contact points
BODY_MASS = 0.08  # kg: Khepera II, about 80 g
WALL_THICKNESS = 0.02  # m: wall segments' radius (thick: no tunnelling even at 1 m/s)
COLLISION_SLOP = 1e-4  # m: allowed overlap (pymunk's default 0.1 would be 10 cm)
FRICTION = 0.3  # body-wall Coulomb friction coefficient
ROBOT, WALL = 1, 2  # collision types
START_MARGIN = 0.01  # m: free clearance around the robot at a random start
TASKS = ("none", "forward")  # reward options
TAU = 2 * math.pi


def _parse_obstacles(obstacles: Any) -> tuple[tuple[float, float, float], ...]:
    """Circular obstacles ``((x, y, r), ...)`` in m; also the string ``"x,y,r;x,y,r"``."""
    raw = obstacles
    if isinstance(obstacles, str):
        try:
            obstacles = [[float(v) for v in part.split(",")] for part in obstacles.split(";") if part.strip()]
        except ValueError as err:
            raise ValueError(f"obstacles must be 'x,y,r;x,y,r;...' in metres, got {raw!r}") from err
    out = []
    for ob in obstacles:
        if (
            len(ob) != 3
            or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in ob)
            or ob[2] <= 0
        ):
            raise ValueError(
                f"each obstacle must be (x, y, r) in metres with finite values and r > 0, got {ob!r}"
            )
        out.append((float(ob[0]), float(ob[1]), float(ob[2])))
    return tuple(out)


def _parse_gains(gains: Any) -> tuple[float, float]:
    """``(gl, gr)`` from "gl,gr" or a pair; each in [0.1, 2]."""
    raw = gains
    if isinstance(gains, str):
        gains = [part for part in gains.split(",") if part.strip()]
    try:
        out = tuple(float(g) for g in gains)
    except (TypeError, ValueError) as err:
        raise ValueError(f"wheel_gains must be 'gl,gr' (two numbers in [0.1, 2]), got {raw!r}") from err
    if len(out) != 2 or not all(math.isfinite(g) and 0.1 <= g <= 2.0 for g in out):
        raise ValueError(f"wheel_gains must be 'gl,gr' (two numbers in [0.1, 2]), got {raw!r}")
    return out  # type: ignore[return-value]


def _check(name: str, value: Any, low: float, high: float = math.inf, integer: bool = False) -> None:
    kind = int if integer else (int, float)
    if (
        isinstance(value, bool)
        or not isinstance(value, kind)
        or not (low <= value <= high and math.isfinite(value))
    ):
        what = "an integer" if integer else "a finite number"
        raise ValueError(f"{name} must be {what} in [{low}, {high}], got {value!r}")


@dataclass
class TurniParams(NoiseParams):
    """Parameters of Turni-v0 (noise fields as in :class:`NoiseParams`, applied to the normalised sensors)."""

    max_wheel_speed: float = field(
        default=0.1, metadata={"help": "wheel speed at motor value 1, m/s", "range": "[0.001, 1]"}
    )
    motor_force: float = field(
        default=0.5,
        metadata={
            "help": "force budget of the wheels on the ground (traction and grip), N",
            "range": "[0.001, 100]",
        },
    )
    arena_size: float = field(
        default=1.0, metadata={"help": "side of the square arena, m", "range": "[0.1, 100]"}
    )
    obstacles: Any = field(
        default=(), metadata={"help": "circular obstacles 'x,y,r;x,y,r' in m (arena centre is 0,0)"}
    )
    dt: float = field(default=0.1, metadata={"help": "control period, s", "range": "[0.001, 1]"})
    substeps: int = field(
        default=5, metadata={"help": "physics steps per control step", "range": "[1, 1000]"}
    )
    task: str = field(
        default="none",
        metadata={
            "help": "reward: none (0) or forward (forward speed / max, -1 on contact)",
            "range": "{none, forward}",
        },
    )
    sensor_range: float = field(
        default=2.0,
        metadata={"help": "normalised sensor values saturate at +-sensor_range", "range": "[1, 100]"},
    )
    render_size: int = field(
        default=256, metadata={"help": "rgb_array image side, pixels", "range": "[16, 4096]"}
    )
    motor_tau: float = field(
        default=0.0,
        metadata={
            "help": "time constant of the first-order motor lag, s (0: the wheels follow at once, the "
            "thesis's robot; TurniIR-v0: 0.1)",
            "range": "[0, 10]",
        },
    )
    wheel_gains: Any = field(
        default="1,1",
        metadata={
            "help": "gains gl,gr of the left and right motor (a miscalibrated wheel: A != I)",
            "range": "[0.1, 2] each",
        },
    )
    dead_band: float = field(
        default=0.0,
        metadata={"help": "motor dead band: |y| below it does not move the wheel", "range": "[0, 0.5]"},
    )
    arena: str = field(
        default="empty",
        metadata={
            "help": "named arena: empty, obstacles (five pillars) or corridor (a 20 cm ring corridor); "
            "'obstacles' are added to it",
            "range": "{empty, obstacles, corridor}",
        },
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        from turni_env.arenas import check_arena

        _check("motor_tau", self.motor_tau, 0.0, 10.0)
        _check("dead_band", self.dead_band, 0.0, 0.5)
        self.wheel_gains = _parse_gains(self.wheel_gains)
        self.arena = check_arena(self.arena)
        _check("max_wheel_speed", self.max_wheel_speed, 0.001, 1.0)
        _check("motor_force", self.motor_force, 0.001, 100.0)
        _check("arena_size", self.arena_size, 0.1, 100.0)
        _check("dt", self.dt, 0.001, 1.0)
        _check("substeps", self.substeps, 1, 1000, integer=True)
        _check("sensor_range", self.sensor_range, 1.0, 100.0)
        _check("render_size", self.render_size, 16, 4096, integer=True)
        if self.task not in TASKS:
            hint = difflib.get_close_matches(str(self.task), TASKS, n=1)
            extra = f" (did you mean {hint[0]!r}?)" if hint else ""
            raise ValueError(f"task must be one of {list(TASKS)}, got {self.task!r}{extra}")
        if self.arena_size <= 2 * BODY_RADIUS + 2 * START_MARGIN:
            raise ValueError(f"arena_size must exceed the robot's diameter, got {self.arena_size!r}")
        self.obstacles = _parse_obstacles(self.obstacles)


@dataclass
class World:
    """The pymunk objects of one arena (built by :func:`build_space`)."""

    space: pymunk.Space
    robot: pymunk.Body
    control: pymunk.Body
    pivot: pymunk.PivotJoint
    gear: pymunk.GearJoint
    contacts: list[int]  # [number of robot-wall/obstacle contacts], kept by the collision callbacks


def build_space(params: TurniParams, x: float, y: float, theta: float) -> World:
    """A fresh space: walls around ``[-L/2, L/2]^2``, obstacles, and the robot at pose ``(x, y, theta)``."""
    space = pymunk.Space()
    space.collision_slop = COLLISION_SLOP
    space.gravity = (0.0, 0.0)  # top-down
    half = params.arena_size / 2 + WALL_THICKNESS  # segment centre lines, so the inner faces are at +-L/2
    corners = [(-half, -half), (half, -half), (half, half), (-half, half)]
    static = space.static_body
    shapes: list[pymunk.Shape] = []
    for i in range(4):
        shapes.append(pymunk.Segment(static, corners[i], corners[(i + 1) % 4], WALL_THICKNESS))
    geometry = arena_geometry(params.arena, params.arena_size, params.obstacles)
    for ox, oy, r in geometry.circles:
        shapes.append(pymunk.Circle(static, r, (ox, oy)))
    for x0, y0, x1, y1 in geometry.boxes:
        shapes.append(pymunk.Poly(static, [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]))
    for s in shapes:
        s.friction = FRICTION
        s.elasticity = 0.0
        s.collision_type = WALL
    space.add(*shapes)

    robot = pymunk.Body(BODY_MASS, pymunk.moment_for_circle(BODY_MASS, 0.0, BODY_RADIUS))
    robot.position = (x, y)
    robot.angle = theta
    body_shape = pymunk.Circle(robot, BODY_RADIUS)
    body_shape.friction = FRICTION
    body_shape.elasticity = 0.0
    body_shape.collision_type = ROBOT
    body_shape.filter = pymunk.ShapeFilter(group=ROBOT_GROUP)  # its own IR rays do not see it
    control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
    control.position = (x, y)
    pivot = pymunk.PivotJoint(control, robot, (0.0, 0.0), (0.0, 0.0))
    pivot.max_bias = 0.0  # velocity constraint only: no position correction
    pivot.max_force = params.motor_force  # N: traction and sideways grip of the wheels
    gear = pymunk.GearJoint(control, robot, 0.0, 1.0)
    gear.max_bias = 0.0
    gear.max_force = params.motor_force * WHEEL_BASE / 2  # N m: the wheels' torque budget about the centre
    space.add(robot, body_shape, control, pivot, gear)

    contacts = [0]

    def begin(arbiter: pymunk.Arbiter, space: pymunk.Space, data: Any) -> None:
        contacts[0] += 1

    def separate(arbiter: pymunk.Arbiter, space: pymunk.Space, data: Any) -> None:
        contacts[0] -= 1

    space.on_collision(ROBOT, WALL, begin=begin, separate=separate)
    return World(space, robot, control, pivot, gear, contacts)


class TurniEnv(gym.Env[np.ndarray, np.ndarray]):
    """A Khepera-like robot whose sensors are its two measured wheel speeds (thesis §6.2, physical version).

    ## Description
    A round robot (70 mm diameter, 53 mm wheel base, 80 g) drives in a walled square arena (side
    ``arena_size``, default 1 m, centred at 0; optional circular obstacles). Motor values set the wheel
    speed commands ``y_i * max_wheel_speed``; the wheels act with a limited force (``motor_force``), so
    the robot follows with a short lag and is stopped by walls. The sensors measure the velocity of the
    wheel contact points along the heading (``v -+ omega * WHEEL_BASE / 2``), normalised by
    ``max_wheel_speed``, plus sensor noise (the noise model of TurniLinear-v0). In free space the
    measured speeds equal the commands (eq. 6.1/6.2 with ``A = I``); against a wall they drop to 0.
    Physics: pymunk, control period ``dt = 0.1 s`` split into ``substeps = 5`` physics steps.

    ## Action Space
    ``Box(-1, 1, (2,), float32)``; commands outside ``[-1, 1]`` saturate (clipped); NaN/inf or a shape
    other than ``(2,)`` raise ``ValueError``.

    | index | meaning                    | unit                     | range   |
    |-------|----------------------------|--------------------------|---------|
    | 0     | left wheel speed command   | ``max_wheel_speed`` (m/s) | [-1, 1] |
    | 1     | right wheel speed command  | ``max_wheel_speed`` (m/s) | [-1, 1] |

    ## Observation Space
    ``Box(-sensor_range, sensor_range, (2,), float32)`` (default 2: headroom for noise and bumps).

    | index | meaning                       | unit                     | range  |
    |-------|-------------------------------|--------------------------|--------|
    | 0     | measured left wheel speed     | ``max_wheel_speed`` (m/s) | [-2, 2] |
    | 1     | measured right wheel speed    | ``max_wheel_speed`` (m/s) | [-2, 2] |

    ``info``: ``x``, ``y`` (m), ``theta`` (rad, in [-pi, pi]), ``forward_speed`` (m/s),
    ``turning_speed`` (rad/s, positive counter-clockwise: right wheel faster; the loop's ``turn`` and
    Rerun's ``speed/turn``, ``(x2 - x1) / 2``, have the same sign), ``wall_contact`` (bool: touching a
    wall or an obstacle).

    ## Rewards
    ``task="none"`` (default): 0, the loop is task-free. ``task="forward"``: ``forward_speed /
    max_wheel_speed`` per step, or -1 while touching a wall or obstacle (drive forward, avoid walls).

    ## Starting State
    At rest, uniformly random position with at least 1 cm clearance from walls and obstacles, uniformly
    random heading; ``reset(options={"pose": (x, y, theta)})`` sets it.

    ## Episode End
    Never terminates; truncated by the registration's ``max_episode_steps = 1000`` (100 s).

    ## Arguments
    ``gym.make("Turni-v0", max_wheel_speed=0.1, motor_force=0.5, arena_size=1.0, obstacles=(), dt=0.1,
    substeps=5, task="none", sensor_range=2.0, noise="gaussian", sigma=0.05, tau=1.0, render_size=256,
    render_mode=None)`` (fields of :class:`TurniParams`), or ``params=TurniParams(...)``;
    ``render_mode="rgb_array"``: ``render()`` is the arena from above, ``(render_size, render_size, 3)
    uint8`` (walls, obstacles, the robot with its wheels and a white heading line; at the default 256 px
    the 70 mm robot is ~16 px wide and its heading visible).

    ## Version History
    * v0: initial version.
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self, params: TurniParams | None = None, render_mode: str | None = None, **kwargs: Any
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.params: TurniParams = make_params(TurniParams, params, kwargs)
        self.render_mode = render_mode
        p = self.params
        high = float(np.float32(p.sensor_range))
        self._high = high
        self.action_space = spaces.Box(-MOTOR_LIMIT, MOTOR_LIMIT, shape=(2,), dtype=np.float32)
        self.observation_space = spaces.Box(-high, high, shape=(2,), dtype=np.float32)
        self._noise = NoiseStream(p, n=2)
        self._h = p.dt / p.substeps
        self._vmax = p.max_wheel_speed
        self._forward_task = p.task == "forward"
        self._geometry: ArenaGeometry = arena_geometry(p.arena, p.arena_size, p.obstacles)
        # motor model: gains, dead band and the first-order lag's factor per physics substep
        self._gains = p.wheel_gains
        self._dead = p.dead_band
        self._plain_motors = p.wheel_gains == (1.0, 1.0) and p.dead_band == 0.0
        lag = math.exp(-p.dt / p.motor_tau) if p.motor_tau > 0 else None  # over one step
        self._lag = lag
        self._lag_mean = p.motor_tau / p.dt * (1.0 - lag) if lag is not None else 1.0
        self._motor = (0.0, 0.0)  # the motors' speeds at the start of the step, m/s
        self._world: World | None = None
        self._painter: ArenaPainter | None = None
        self._info: dict[str, Any] = {}

    # -- state -------------------------------------------------------------------------------------------
    def _random_pose(self) -> tuple[float, float, float]:
        p, rng = self.params, self.np_random
        reach = p.arena_size / 2 - BODY_RADIUS - START_MARGIN
        for _ in range(10000):
            x, y = rng.uniform(-reach, reach, size=2)
            if clearance(self._geometry, p.arena_size, x, y) >= BODY_RADIUS + START_MARGIN:
                return float(x), float(y), float(rng.uniform(-math.pi, math.pi))
        raise ValueError("no free start position: the obstacles cover the arena")

    def _measure(self) -> tuple[float, float, float, float]:
        """Measured (left, right) wheel speeds in m/s, forward speed m/s, turning speed rad/s."""
        assert self._world is not None, "call reset() first"
        robot = self._world.robot
        vx, vy = robot.velocity
        c, s = robot.rotation_vector
        v = vx * c + vy * s  # velocity along the heading
        w = robot.angular_velocity
        half = w * (WHEEL_BASE / 2)
        return v - half, v + half, v, w

    def _observe(self, left: float, right: float) -> np.ndarray:
        eta = self._noise.next()
        h, k = self._high, 1.0 / self._vmax
        return np.array(
            (min(max(left * k + eta[0], -h), h), min(max(right * k + eta[1], -h), h)), dtype=np.float32
        )

    def _make_info(self, v: float, w: float) -> dict[str, Any]:
        assert self._world is not None, "call reset() first"
        robot = self._world.robot
        x, y = robot.position
        return {
            "x": x,
            "y": y,
            "theta": math.remainder(robot.angle, TAU),
            "forward_speed": v,
            "turning_speed": w,
            "wall_contact": self._world.contacts[0] > 0,
        }

    # -- gymnasium API -----------------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        pose = (options or {}).get("pose")
        if pose is None:
            pose = self._random_pose()
        elif len(pose) != 3 or not all(math.isfinite(float(v)) for v in pose):
            raise ValueError(f"options['pose'] must be (x, y, theta) with finite values, got {pose!r}")
        self._world = build_space(self.params, float(pose[0]), float(pose[1]), float(pose[2]))
        self._motor = (0.0, 0.0)
        eta = self._noise.reset(self.np_random, new_rng=seed is not None)  # at rest: x_0 = eta_0
        h = self._high
        obs = np.array((min(max(eta[0], -h), h), min(max(eta[1], -h), h)), dtype=np.float32)
        self._info = self._make_info(0.0, 0.0)
        return obs, dict(self._info)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._world is None:
            raise RuntimeError("call reset() before step()")
        y1, y2 = motor_commands(action)  # validated and saturated
        vmax = self._vmax
        if not self._plain_motors:
            y1, y2 = self._motor_targets(y1, y2)
        vl = y1 * vmax  # m/s: the motors' set speeds
        vr = y2 * vmax
        world = self._world
        if self._lag is None:
            self._drive(vl, vr)
            space_step, h = world.space.step, self._h
            for _ in range(self.params.substeps):
                space_step(h)
            left, right, v_meas, w_meas = self._measure()
        else:
            left, right, v_meas, w_meas = self._lagged_step(vl, vr)
        obs = self._observe(left, right)
        info = self._make_info(v_meas, w_meas)
        self._info = info
        reward = 0.0
        if self._forward_task:
            reward = -1.0 if info["wall_contact"] else v_meas / vmax
        return obs, reward, False, False, info

    def _motor_targets(self, y1: float, y2: float) -> tuple[float, float]:
        """Set speeds (in units of max_wheel_speed) of commands y1, y2 after dead band and gains:
        ``g_i sign(y_i) max(|y_i| - d, 0) / (1 - d)`` (continuous; full command still gives g_i)."""
        d, (gl, gr) = self._dead, self._gains
        if d > 0.0:
            k = 1.0 / (1.0 - d)
            y1 = math.copysign(max(abs(y1) - d, 0.0) * k, y1)
            y2 = math.copysign(max(abs(y2) - d, 0.0) * k, y2)
        return gl * y1, gr * y2

    def _lagged_step(self, vl: float, vr: float) -> tuple[float, float, float, float]:
        """First-order motor lag (time constant ``motor_tau``), exact over the control step.

        Each motor's speed u moves towards its set speed v: ``u(s) = v + (u_0 - v) exp(-s / motor_tau)``.
        The wheels travel the step's mean speed ``v + (u_0 - v) (motor_tau / dt)(1 - exp(-dt /
        motor_tau))``, which the control body imposes for the whole step (one Python update per step,
        so the lag costs nothing per substep); that mean is also what an encoder reports (ticks counted
        over the period). The motor ends at ``v + (u_0 - v) exp(-dt / motor_tau)`` less what its wheel
        could not travel (a wheel stalled by a wall: the motor restarts from the wheel's speed).
        Returns :meth:`_measure` after the step.
        """
        a, m = self._lag, self._lag_mean
        assert a is not None, "_lagged_step needs motor_tau > 0"
        assert self._world is not None, "call reset() first"
        ul, ur = self._motor
        ml, mr = vl + (ul - vl) * m, vr + (ur - vr) * m
        self._drive(ml, mr)
        space_step, h = self._world.space.step, self._h
        for _ in range(self.params.substeps):
            space_step(h)
        measured = self._measure()
        wl, wr = measured[0], measured[1]
        self._motor = (vl + (ul - vl) * a - (ml - wl), vr + (ur - vr) * a - (mr - wr))
        return measured

    def _drive(self, vl: float, vr: float) -> None:
        """Move the control body as wheel speeds ``vl, vr`` (m/s) want the robot to move."""
        world = self._world
        assert world is not None, "call reset() first"
        robot, control = world.robot, world.control
        v = 0.5 * (vl + vr)  # commanded forward speed, m/s
        w = (vr - vl) / WHEEL_BASE  # commanded turning speed, rad/s
        px, py = robot.position
        c, s = robot.rotation_vector
        # The control body moves as the robot should: rotating with w about the instantaneous centre of
        # curvature (ICC) at distance v / w on the left; the pivot's anchor on it is the robot's centre,
        # so the anchor's velocity turns with the robot during the substeps (no per-substep Python).
        if w != 0.0:
            radius = v / w
            control.position = (px - s * radius, py + c * radius)
            control.angle = 0.0
            control.velocity = (0.0, 0.0)
            world.pivot.anchor_a = (s * radius, -c * radius)
        else:
            control.position = (px, py)
            control.angle = 0.0
            control.velocity = (v * c, v * s)
            world.pivot.anchor_a = (0.0, 0.0)
        control.angular_velocity = w

    def render(self) -> np.ndarray | None:
        """``rgb_array``: the arena seen from above, ``(render_size, render_size, 3) uint8``."""
        if self.render_mode is None:
            gym.logger.warn(
                "render() called without render_mode; use gym.make('Turni-v0', render_mode='rgb_array')"
            )
            return None
        if self._world is None:
            raise RuntimeError("call reset() before render()")
        if self._painter is None:
            p = self.params
            g = self._geometry
            self._painter = ArenaPainter(
                p.arena_size, 2 * WALL_THICKNESS, g.circles, size=p.render_size, boxes=g.boxes
            )
        i = self._info
        return self._painter.draw(i["x"], i["y"], i["theta"], BODY_RADIUS, WHEEL_BASE, i["wall_contact"])
