"""The lab's pipeline: experiment <-> simulation mapping, fits, figures and the CLI."""

__version__ = "0.1.0"
