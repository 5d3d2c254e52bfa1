"""find-gcp: find ArUco ground control point markers in drone photos and write GCP files."""

import logging

__version__ = "0.1.0"

logging.getLogger(__name__).addHandler(logging.NullHandler())
