//! Pad sensing and calibration (issue: sensing).
