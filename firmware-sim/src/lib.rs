//! stencil-sim: the turbulent-wind plant, simulated autopilots, and the paper's experiments.
