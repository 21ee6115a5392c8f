"""microbeam: modelling, controlled-Lagrangian control and robustness of a rotating microbeam.

The package follows the data flow of the design notes: device parameters ->
modal basis -> :class:`HubBeamModel` -> controller -> closed loop -> simulation
and analysis. Every stage returns a new immutable object.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("microbeam")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
