"""Navigation: grid MDPs, value iteration, R-Max, EKF localisation and the grid-move executor."""
