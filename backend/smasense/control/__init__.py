"""Control: plans and the one control tick, with what acts in it (the hard trip and readback checks, the
supervisor and its thermal models, the watchdog, the contact reflex, the camera's lone outliers); a plan run
without a server on a simulated rig (batch.py); the paper's campaign grid (grid.py)."""
