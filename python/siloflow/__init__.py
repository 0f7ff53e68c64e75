"""siloflow: silo discharge DEM study (Rust engine, Python analysis)."""

from siloflow._core import __version__, contact_time

__all__ = ["__version__", "contact_time"]
