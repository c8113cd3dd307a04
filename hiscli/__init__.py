"""hiscli: analysis toolkit for half-cars with a hydraulically interconnected suspension (HIS).

Inside the package every quantity is SI and every frequency is angular (rad/s).  Hz and unit
strings appear only at the edges: configs, command-line options, tables and figures.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("hiscli")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"
