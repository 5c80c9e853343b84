"""Example followbench scenario pack: ``hospital-ward-v1``."""

from __future__ import annotations

from followbench_hospital.ward import HospitalWard

__version__ = "0.1.0"
__all__ = ["HospitalWard", "__version__"]
