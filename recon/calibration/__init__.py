"""Calibration readers and writers: COLMAP, EasyMocap yml, OpenCV xml, Middlebury par,
Pose2Sim TOML."""

from recon.calibration.colmap import read_colmap, write_colmap_text
from recon.calibration.easymocap import read_easymocap, write_easymocap
from recon.calibration.middlebury import read_middlebury_par
from recon.calibration.opencv_xml import read_opencv_xml
from recon.calibration.pose2sim import read_pose2sim_toml

__all__ = [
    "read_colmap",
    "read_easymocap",
    "read_middlebury_par",
    "read_opencv_xml",
    "read_pose2sim_toml",
    "write_colmap_text",
    "write_easymocap",
]
