"""Navigation: the estimator between acoustic fixes (a linear Kalman filter with known heading)."""
