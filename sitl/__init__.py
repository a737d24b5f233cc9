"""Simulated fleet: JSBSim multirotors, each a MAVLink vehicle on UDP (imports nothing of ours)."""
