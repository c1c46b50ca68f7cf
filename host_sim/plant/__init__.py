"""The simulated world: the quadrotor, the ARVA receiver and the faults of its measurements."""
