"""uvms: underwater vehicle-manipulator simulation and DTDE control."""

__version__ = "0.1.0"
