"""The office: map files, the fast grid simulator and the pybullet world."""
