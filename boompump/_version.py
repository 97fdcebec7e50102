"""The package version (one place: `boompump.__version__`, the results files' ``boompump_version``)."""

__version__ = "0.1.0"
