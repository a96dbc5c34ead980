"""The gaitd service: config, fixed-period loop, state machine, safety, links, CLI."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("gaitd")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0+unknown"
