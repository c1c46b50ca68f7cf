"""The controller implementations behind one protocol: the numpy float32 references (controller, localisation, math routines) and the host builds of the generated C."""
