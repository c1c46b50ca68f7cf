"""Single flights: the paper scenario (arva-es sim / run) and the MIL = SIL = PIL comparison."""
