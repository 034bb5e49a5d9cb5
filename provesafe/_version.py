"""The version of provesafe (one place; the facade and the file formats read it)."""

__version__ = "0.1.0"
