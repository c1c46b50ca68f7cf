"""The closed loops: plant, receiver and a controller tick by tick, in Python or compiled C, with the localisation run as the firmware's caller runs it."""
