"""Independent checks of a plan's waypoints, shared through the ``check_waypoints`` fixture.

The footprint is geometry.footprint_polygon's (everything the robot covers on the floor, the
wheels included), checked with shapely against the un-inflated obstacles and the workspace
box, at every waypoint and along the straight interpolation between consecutive waypoints of
one shape (the move the rigid MPC makes between them), so densely that no point of the body
moves more than independent_checks.WAYPOINT_STEP_M between two checked poses
(tests/independent_checks.py). Nothing here calls the planner's own checks.
"""

from __future__ import annotations

import pytest
from independent_checks import assert_waypoints_clear


@pytest.fixture
def check_waypoints():
    """check(waypoints, scenario): start and goal ends, and clearance > 0 along the moves."""
    return assert_waypoints_clear
