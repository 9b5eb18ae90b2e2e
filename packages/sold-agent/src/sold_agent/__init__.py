"""The SOLD agent (ICML 2025) in PyTorch; the command line is ``sold-agent`` (``sold_agent.cli``)."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("sold-agent")
except PackageNotFoundError:  # a source tree on sys.path without an install
    __version__ = "0+unknown"
