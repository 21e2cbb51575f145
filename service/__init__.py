"""Knotwork's service layer: the OpenCascade bridge, exchange formats, REST API, jobs and CLI."""

__version__ = "0.1.0"
