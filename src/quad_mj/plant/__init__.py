"""The realistic plant around the rigid body: wind (Dryden turbulence, gusts), rotor drag, sensor
noise and delay, the paper's lumped disturbances d1..d6 and timed events (the mass drop)."""
