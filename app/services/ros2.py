"""A plan as ROS 2 messages in their JSON form: the field names and nesting of the .msg
definitions (docs/exports.md).

- ``nav_msgs/msg/Path``: ``header`` (``stamp`` = the request's ``start_time``,
  ``frame_id``) and one ``geometry_msgs/msg/PoseStamped`` per plan sample k, stamped
  ``start_time + t_k``, at ``position`` (x_k, y_k, 0) with the yaw quaternion of the
  heading, ``orientation`` = (0, 0, sin(theta_k / 2), cos(theta_k / 2)) (x, y, z, w).
- ``trajectory_msgs/msg/JointTrajectory``: the same header, ``joint_names`` (left, right
  wheel) and one point per sample: ``positions`` the wheel angles [rad] (the trapezoidal
  integral of the wheel speeds from 0 at t = 0), ``velocities`` the wheel speeds [rad/s],
  ``accelerations`` empty (unspecified), ``effort`` the motor torque references [N m]
  (linear between the planner's reference times), ``time_from_start`` = t_k.

A time is ``{sec, nanosec}`` (``builtin_interfaces/msg/Time`` / ``Duration``), t_k rounded
to the nanosecond.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from app.schemas.export import Ros2ExportRequest

if TYPE_CHECKING:
    from app.services.exports import Samples

NS = 1_000_000_000


def _stamps(base_ns: int, t: np.ndarray) -> list[dict[str, int]]:
    total = base_ns + np.rint(t * NS).astype(np.int64)
    return [{"sec": int(n // NS), "nanosec": int(n % NS)} for n in total]


def wheel_angles(t: np.ndarray, speed: np.ndarray) -> np.ndarray:
    """Wheel angle [rad] at the samples: the trapezoidal integral of ``speed`` [rad/s]."""
    out = np.zeros_like(speed)
    out[1:] = np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t))
    return out


def export(req: Ros2ExportRequest, s: Samples) -> dict[str, Any]:
    """``path`` (nav_msgs/msg/Path) and ``joint_trajectory``
    (trajectory_msgs/msg/JointTrajectory) of the plan's samples."""
    base_ns = req.start_time.sec * NS + req.start_time.nanosec
    header = {
        "stamp": {"sec": req.start_time.sec, "nanosec": req.start_time.nanosec},
        "frame_id": req.frame_id,
    }
    stamps = _stamps(base_ns, s.t)
    rel = _stamps(0, s.t)
    half = 0.5 * s.heading
    qz, qw = np.sin(half), np.cos(half)
    poses = [
        {
            "header": {"stamp": stamps[k], "frame_id": req.frame_id},
            "pose": {
                "position": {"x": float(s.x[k]), "y": float(s.y[k]), "z": 0.0},
                "orientation": {"x": 0.0, "y": 0.0, "z": float(qz[k]), "w": float(qw[k])},
            },
        }
        for k in range(s.t.size)
    ]
    pos_l, pos_r = wheel_angles(s.t, s.wheel_left), wheel_angles(s.t, s.wheel_right)
    points = [
        {
            "positions": [float(pos_l[k]), float(pos_r[k])],
            "velocities": [float(s.wheel_left[k]), float(s.wheel_right[k])],
            "accelerations": [],
            "effort": [float(s.torque_left[k]), float(s.torque_right[k])],
            "time_from_start": rel[k],
        }
        for k in range(s.t.size)
    ]
    return {
        "path": {"header": header, "poses": poses},
        "joint_trajectory": {
            "header": header,
            "joint_names": list(req.joint_names),
            "points": points,
        },
        "warnings": [],
    }
