"""The rig emulator behind `smsi rig`: the paper's flexible link, its sensors and actuator, in real time.

sensors.py    encoder, tachometer, tip camera, amplifier, limit switches (pure math per tick)
emulator.py   the process: clock, plant by exact zero-order hold, the rig link (fmus/hil/rig_link.py)
"""
