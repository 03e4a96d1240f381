"""The numpy quaternion conversions agree with scipy's on random rotations."""

import numpy as np
from scipy.spatial.transform import Rotation

from pgp_world.transforms import matrix_to_quaternion, quaternion_to_matrix


def test_quaternion_matrix_round_trip_matches_scipy():
    for quaternion in Rotation.random(500, random_state=7).as_quat():
        expected = Rotation.from_quat(quaternion).as_matrix()
        np.testing.assert_allclose(quaternion_to_matrix(quaternion), expected, atol=1e-12)
        back = matrix_to_quaternion(expected)
        assert back[3] >= 0
        np.testing.assert_allclose(Rotation.from_quat(back).as_matrix(), expected, atol=1e-12)


def test_half_turns_take_the_non_trace_branches():
    for axis in np.eye(3):
        rotation = Rotation.from_rotvec(np.pi * axis).as_matrix()
        np.testing.assert_allclose(quaternion_to_matrix(matrix_to_quaternion(rotation)), rotation,
                                   atol=1e-12)
