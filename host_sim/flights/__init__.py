"""Single flights: the paper scenario (arva-es sim / run), the MIL = SIL = PIL comparison, and
a PX4 flight log run through the library again (arva-es replay)."""
