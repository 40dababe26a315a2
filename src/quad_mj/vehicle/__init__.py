"""The vehicle: the airframe read from MJCF (mass, inertia, rotor table, allocation, limits), the
mixer (wrench -> rotor thrusts, Section 2.1), flyability, rotor groups, scene meshes."""
