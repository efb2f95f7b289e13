"""The planar two-link flexible arm: parameters, the rigid model, and (to come) the flexible plant FMU."""
