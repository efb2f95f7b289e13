"""The planar two-link flexible arm: parameters (params.py), the rigid model (rigid.py), the flexible
model and its integrator (model.py), the plant FMU's interface (interface.py) and wrapper (smsi_arm_fmu.py)."""
