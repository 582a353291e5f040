"""Calibration readers and writers: COLMAP, EasyMocap yml, OpenCV xml, Middlebury par."""

from recon.calibration.colmap import read_colmap, write_colmap_text
from recon.calibration.easymocap import read_easymocap, write_easymocap
from recon.calibration.middlebury import read_middlebury_par
from recon.calibration.opencv_xml import read_opencv_xml

__all__ = [
    "read_colmap",
    "read_easymocap",
    "read_middlebury_par",
    "read_opencv_xml",
    "write_colmap_text",
    "write_easymocap",
]
