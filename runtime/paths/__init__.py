"""Paths: the Path contract and validators (base), the built-in curves, splines, expression and
surface curves (:mod:`quadpath.paths.expression`, :mod:`quadpath.paths.surface`, imported on
use: they need SymPy), the closest-point projection and the deviation frame."""

from quadpath.paths.base import (
    JET_ORDER,
    Path,
    YawReferencedPath,
    check_vertical_tangent,
    max_tangent_elevation,
    min_angle_from_vertical,
    with_yaw_reference,
)
from quadpath.paths.builtin import Circle, FigureEight, Helix, Line, Viviani
from quadpath.paths.frames import deviation_frames, frame_at, wrap_angle
from quadpath.paths.projection import (
    ProjectionResult,
    ProjectionStatus,
    Projector,
    arc_increment,
    global_search,
    newton,
    project_points,
)
from quadpath.paths.spline import SplinePath

__all__ = [
    "JET_ORDER", "Circle", "FigureEight", "Helix", "Line", "Path", "ProjectionResult",
    "ProjectionStatus", "Projector", "SplinePath", "Viviani", "YawReferencedPath",
    "arc_increment", "check_vertical_tangent", "deviation_frames", "frame_at", "global_search",
    "max_tangent_elevation", "min_angle_from_vertical", "newton", "project_points",
    "with_yaw_reference", "wrap_angle",
]
