"""UR5 kinematics from its standard DH table: forward, closed-form inverse and a refinement.

The closed form gives every branch (up to eight) at once, which lets the caller pick the one
nearest a seed configuration; PyBullet's iterative solver only finds one, unpredictably.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pgp_world.transforms import invert, rotation_angle


@dataclass(frozen=True)
class DHTable:
    """Standard Denavit-Hartenberg parameters (metres, radians) of a six-joint arm."""

    d: tuple[float, ...] = (0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823)
    a: tuple[float, ...] = (0.0, -0.425, -0.39225, 0.0, 0.0, 0.0)
    alpha: tuple[float, ...] = (np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0)


UR5_DH = DHTable()
_BRANCH_SLACK = 1e-9  # acos/asin arguments this far outside [-1, 1] are clipped, not rejected


def dh_transform(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    """Rot_z(theta) Trans_z(d) Trans_x(a) Rot_x(alpha)."""
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def forward_kinematics(q: np.ndarray, dh: DHTable = UR5_DH) -> np.ndarray:
    """(7, 4, 4) frames 0..6 of the DH chain in the base frame (frame 0 is the identity)."""
    frames = np.empty((7, 4, 4))
    frames[0] = np.eye(4)
    for i in range(6):
        frames[i + 1] = frames[i] @ dh_transform(q[i], dh.d[i], dh.a[i], dh.alpha[i])
    return frames


def flange_transform(q: np.ndarray, dh: DHTable = UR5_DH) -> np.ndarray:
    """Frame 6 (the wrist-3 flange) in the base frame."""
    frame = np.eye(4)
    for i in range(6):
        frame = frame @ dh_transform(q[i], dh.d[i], dh.a[i], dh.alpha[i])
    return frame


def _acos(value: float) -> float | None:
    if abs(value) > 1.0 + _BRANCH_SLACK:
        return None
    return float(np.arccos(np.clip(value, -1.0, 1.0)))


def analytic_solutions(flange: np.ndarray, dh: DHTable = UR5_DH) -> np.ndarray:
    """(k, 6) joint vectors in (-pi, pi] reaching the flange pose, k <= 8 (0 if unreachable).

    The classic UR decomposition: shoulder pan from the wrist-centre position, wrist 2 from
    the flange height above the pan plane, wrist 3 from the orientation, then a planar
    two-link problem in frame 1 for shoulder lift and elbow, and wrist 1 takes up the rest.
    """
    d1, d4, d5, d6 = dh.d[0], dh.d[3], dh.d[4], dh.d[5]
    a2, a3 = dh.a[1], dh.a[2]
    wrist = flange @ np.array([0.0, 0.0, -d6, 1.0])
    radius = float(np.hypot(wrist[0], wrist[1]))
    if radius < 1e-12:
        return np.empty((0, 6))
    spread = _acos(d4 / radius)
    if spread is None:
        return np.empty((0, 6))
    base_to_flange = invert(flange)
    solutions = []
    for theta1 in (np.arctan2(wrist[1], wrist[0]) + sign * spread + np.pi / 2 for sign in (1, -1)):
        s1, c1 = np.sin(theta1), np.cos(theta1)
        wrist2 = _acos((flange[0, 3] * s1 - flange[1, 3] * c1 - d4) / d6)
        if wrist2 is None:
            continue
        for theta5 in (wrist2, -wrist2):
            s5 = np.sin(theta5)
            x_axis, y_axis = base_to_flange[:3, 0], base_to_flange[:3, 1]
            if abs(s5) < 1e-9:
                theta6 = 0.0  # wrist singularity: wrist 1 and 3 align, any split is a solution
            else:
                theta6 = float(
                    np.arctan2(
                        (-x_axis[1] * s1 + y_axis[1] * c1) / s5,
                        (x_axis[0] * s1 - y_axis[0] * c1) / s5,
                    )
                )
            t01 = dh_transform(theta1, d1, 0.0, dh.alpha[0])
            t45 = dh_transform(theta5, d5, 0.0, dh.alpha[4])
            t56 = dh_transform(theta6, d6, 0.0, dh.alpha[5])
            t14 = invert(t01) @ flange @ invert(t45 @ t56)
            px, py = t14[0, 3], t14[1, 3]
            elbow = _acos((px**2 + py**2 - a2**2 - a3**2) / (2.0 * a2 * a3))
            if elbow is None:
                continue
            for theta3 in (elbow, -elbow):
                theta2 = float(
                    np.arctan2(py, px)
                    - np.arctan2(a3 * np.sin(theta3), a2 + a3 * np.cos(theta3))
                )
                t12 = dh_transform(theta2, 0.0, a2, dh.alpha[1])
                t23 = dh_transform(theta3, 0.0, a3, dh.alpha[2])
                t34 = invert(t12 @ t23) @ t14
                theta4 = float(np.arctan2(t34[1, 0], t34[0, 0]))
                solutions.append((theta1, theta2, theta3, theta4, theta5, theta6))
    if not solutions:
        return np.empty((0, 6))
    return np.angle(np.exp(1j * np.array(solutions)))


def pose_error(q: np.ndarray, flange: np.ndarray, dh: DHTable = UR5_DH) -> tuple[float, float]:
    """Position (m) and rotation (rad) error of the flange at q against a target flange pose."""
    reached = flange_transform(q, dh)
    return (
        float(np.linalg.norm(reached[:3, 3] - flange[:3, 3])),
        rotation_angle(reached[:3, :3], flange[:3, :3]),
    )


def jacobian(q: np.ndarray, dh: DHTable = UR5_DH) -> np.ndarray:
    """(6, 6) geometric Jacobian of the flange (linear rows first) in the base frame."""
    frames = forward_kinematics(q, dh)
    tip = frames[6][:3, 3]
    result = np.empty((6, 6))
    for i in range(6):
        axis = frames[i][:3, 2]
        result[:3, i] = np.cross(axis, tip - frames[i][:3, 3])
        result[3:, i] = axis
    return result


def refine(
    q: np.ndarray,
    flange: np.ndarray,
    max_iterations: int,
    tolerance: float,
    dh: DHTable = UR5_DH,
    damping: float = 1e-4,
) -> np.ndarray:
    """Damped least-squares steps from q towards the flange pose, until within tolerance.

    The closed form loses digits near singular wrists and at the edge of the workspace; a
    few Newton steps recover them.
    """
    q = np.array(q, dtype=float)
    for _ in range(max_iterations):
        reached = flange_transform(q, dh)
        position_error = flange[:3, 3] - reached[:3, 3]
        relative = flange[:3, :3] @ reached[:3, :3].T
        angle = rotation_angle(reached[:3, :3], flange[:3, :3])
        if np.linalg.norm(position_error) <= tolerance and angle <= tolerance:
            break
        axis = np.array(
            [relative[2, 1] - relative[1, 2], relative[0, 2] - relative[2, 0],
             relative[1, 0] - relative[0, 1]]
        )
        norm = np.linalg.norm(axis)
        rotation_error = axis / norm * angle if norm > 1e-12 else np.zeros(3)
        error = np.concatenate([position_error, rotation_error])
        jac = jacobian(q, dh)
        q = q + jac.T @ np.linalg.solve(jac @ jac.T + damping * np.eye(6), error)
    return q
