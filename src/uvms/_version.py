"""The package version, apart so that any module can read it without importing ``uvms``."""

__version__ = "0.1.0"
