"""Robot variants shared by the kinematics tests."""

from cornerlab.models.robot_params import default_robot


def variant_robot(tool_offset=True):
    """Other lengths, reversed joints 2 and 5, encoder zero errors and (optionally) a tool
    offset: every DH input of the parameter file is exercised."""
    p = default_robot()
    p.name = "variant"
    for i, (d, a) in enumerate([(0.5, 0.17), (0.0, 0.5), (0.0, 0.0), (0.63, 0.0), (0.0, 0.0),
                                 (0.08, 0.0)]):
        p.joints[i].d, p.joints[i].a = d, a
    p.joints[1].sign = -1.0
    p.joints[4].sign = -1.0
    for i, z in enumerate([0.01, -0.02, 0.015, 0.03, -0.01, 0.02]):
        p.joints[i].zero_offset = z
    if tool_offset:
        p.tool.tracked_point = [0.01, -0.02, 0.07]
    return p
