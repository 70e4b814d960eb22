"""MuJoCo plant: Panda with PD + gravity compensation at 1 kHz, environments, momentum observer."""
