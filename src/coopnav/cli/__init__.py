"""The ``coopnav`` command line: thin wrappers around the Python API.

Each module registers its commands on :data:`app`.
"""

from coopnav.cli import _batch, _comms, _config, _fly, _maps, _report  # noqa: F401
from coopnav.cli._app import app

__all__ = ["app"]
