"""Ramp co-simulation controller: decision, planner and the SUMO loop."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("ramp-planner")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"
