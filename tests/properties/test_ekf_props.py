"""EKF invariants under arbitrary odometry and measurement sequences (Hypothesis)."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from nav.ekf import PoseEkf

finite = st.floats(-3.0, 3.0, allow_nan=False)
small_pos = st.floats(1e-6, 1.0, allow_nan=False)

odometry = st.tuples(st.floats(-0.5, 0.5), st.floats(-0.05, 0.05), st.floats(-1.0, 1.0),
                     st.floats(0.0, 1e-2))
measurement = st.tuples(st.floats(-20, 20), st.floats(-20, 20), st.floats(-10, 10),
                        small_pos, small_pos, small_pos, st.floats(-0.9, 0.9))
steps = st.lists(st.one_of(odometry.map(lambda o: ("odom", o)),
                           measurement.map(lambda m: ("meas", m))), min_size=1, max_size=40)


def _psd_symmetric(p: np.ndarray) -> bool:
    return bool(np.allclose(p, p.T, atol=0.0)
                and np.linalg.eigvalsh(p).min() >= -1e-12 * max(1.0, np.abs(p).max()))


@settings(max_examples=150, deadline=None)
@given(x=finite, y=finite, th=finite, sig=small_pos, seq=steps)
def test_covariance_stays_symmetric_psd(x: float, y: float, th: float, sig: float,
                                        seq: list[tuple[str, tuple[float, ...]]]) -> None:
    ekf = PoseEkf(x, y, th, np.diag([sig, sig, sig]))
    for kind, v in seq:
        if kind == "odom":
            dx, dy, dth, var = v
            ekf.predict(dx, dy, dth, np.diag([var, var * 0.1, var]))
        else:
            zx, zy, zth, sx, sy, sth, rho = v
            c = rho * math.sqrt(sx * sy)
            r = np.array([[sx, c, 0.0], [c, sy, 0.0], [0.0, 0.0, sth]])
            ekf.update_pose(np.array([zx, zy, zth]), r)
        p = ekf.covariance
        assert np.all(np.isfinite(p))
        assert _psd_symmetric(p)
        assert -math.pi < ekf.mean[2] <= math.pi
