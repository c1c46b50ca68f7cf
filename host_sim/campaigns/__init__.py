"""Campaigns: the spec, one run, the runner, the report and the tuner."""
