"""Robot and motor physics: the corrected equations of the source paper.

No web or optimiser imports live here. See ``docs/model.md`` for the equations.
"""

from model.params import RobotParams, default_robot

__all__ = ["RobotParams", "default_robot"]
