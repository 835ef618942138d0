"""The paper's contact campaign (Jing et al. 2024, section IV.B): the force plate parallel to the limb at four
distances from the tip's neutral position, each run at four SMA temperature limits. A campaign's default grid,
the guided workflow's and the reproduction's are these."""

PLATES_MM: tuple[float, ...] = (20.0, 30.0, 40.0, 50.0)     # delta_L^MAX, mm
T_MAX_C: tuple[float, ...] = (85.0, 100.0, 115.0, 130.0)     # T^MAX, degC
