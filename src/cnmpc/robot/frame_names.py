"""The names RobotModel reserves for its first and last frames."""

#: Frame 0 of every robot: the chain's base (a URDF's base link is renamed if it clashes).
BASE_LINK = "base"
#: The end-effector frame after the last link.
TOOL_LINK = "tool"
