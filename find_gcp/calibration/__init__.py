"""Camera calibration with ChArUco or chessboard boards, camera model files, undistortion.

Flow: :class:`BoardSpec` (print it with :func:`write_board`) -> :class:`BoardDetector` finds
its corners in each photo -> :func:`calibrate` -> :class:`CameraModel` (save/load OpenCV YAML,
find-gcp JSON, ODM cameras.json) -> :class:`Undistorter` for images, :func:`undistort_photos`
for photos and folders, :func:`undistort_points` for pixel coordinates.
"""

from .boards import CHARUCO, CHESSBOARD, BoardLayout, BoardSpec
from .calibrate import Calibration, CalibrationSettings, Rejected, calibrate
from .corners import BoardDetector, BoardView
from .model import MODELS, CameraModel
from .printing import write_board
from .undistort import Undistorter, undistort_points
from .undistort_folders import UndistortRun, undistort_photos

__all__ = [
    "CHARUCO", "CHESSBOARD", "BoardLayout", "BoardSpec", "BoardDetector", "BoardView", "Calibration",
    "CalibrationSettings", "CameraModel", "MODELS", "Rejected", "UndistortRun", "Undistorter", "calibrate",
    "undistort_photos", "undistort_points", "write_board",
]
