"""The pymunk space of a layout: static shelves and walls, one dragged disc per robot.

One job: build the physics the world steps.  Each robot is a dynamic disc dragged by a
kinematic control body through a pivot joint whose force is bounded (pymunk's tank
pattern): the controller (:mod:`tendernet.sim2d.steering`) sets only the control bodies'
velocities, the joint bounds the acceleration to the spec's ``accel`` (the braking law
counts on that bound), and the physics, not the controller, keeps robots out of shelves:
shelves and walls are static boxes.  Every shape is frictionless, so a robot pushed against
a shelf or another robot slides along it.
"""

from __future__ import annotations

from dataclasses import dataclass

import pymunk

from tendernet.sim2d.layout import Layout

ROBOT, STATIC = 1, 2  # collision types: robot-robot contacts are counted, shelves only collide


@dataclass(frozen=True)
class RobotSpec:
    id: str
    start: tuple[float, float]
    radius: float = 0.45
    speed_empty: float = 1.5  # Table 7: no-load speed
    speed_loaded: float = 1.0  # Table 7: loaded speed
    accel: float = 1.0  # m/s^2, bounded by the joint's force
    mass: float = 100.0


def build_space(layout: Layout, robots: list[RobotSpec]) -> tuple[pymunk.Space, list[pymunk.Body], list[pymunk.Body]]:
    """The space with ``layout``'s obstacles and ``robots`` at their starts: (space, the robots' discs,
    their control bodies), both in the order of ``robots``."""
    space = pymunk.Space()
    space.gravity = (0.0, 0.0)
    space.iterations = 20
    for o in layout.obstacles:
        (x0, y0), (x1, y1) = o.min, o.max
        box = pymunk.Poly(space.static_body, [(x0, y0), (x1, y0), (x1, y1), (x0, y1)])
        box.collision_type, box.friction = STATIC, 0.0
        space.add(box)
    bodies, controls = [], []
    for spec in robots:
        body = pymunk.Body(spec.mass, pymunk.moment_for_circle(spec.mass, 0, spec.radius))
        body.position = spec.start
        shape = pymunk.Circle(body, spec.radius)
        shape.collision_type, shape.friction = ROBOT, 0.0
        control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        control.position = spec.start
        joint = pymunk.PivotJoint(control, body, (0, 0), (0, 0))
        joint.max_bias, joint.max_force = 0.0, spec.mass * spec.accel
        space.add(body, shape, control, joint)
        bodies.append(body)
        controls.append(control)
    return space, bodies, controls
