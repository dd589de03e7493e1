"""tiltctl: the design world (float64) of the tilt-rotor NN-SMC toolchain."""

__version__ = "0.1.0"
