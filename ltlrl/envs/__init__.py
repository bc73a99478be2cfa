"""ltlrl.envs: labelled environments (grid worlds; importing this registers
``ltlrl/GridWorld-v0`` with gymnasium)."""

import gymnasium as _gym

from ltlrl.envs.chapter4 import CHAPTER4_MAP, CHAPTER4_TASK, chapter4_world
from ltlrl.envs.gridworld import (ACTION_NAMES, ACTIONS, GridWorld, GridWorldEnv, plot_gridworld,
                                  render_rgb)

if "ltlrl/GridWorld-v0" not in _gym.registry:
    _gym.register(id="ltlrl/GridWorld-v0", entry_point="ltlrl.envs.gridworld:GridWorldEnv",
                  max_episode_steps=200)

__all__ = ["ACTIONS", "ACTION_NAMES", "CHAPTER4_MAP", "CHAPTER4_TASK", "GridWorld",
           "GridWorldEnv", "chapter4_world", "plot_gridworld", "render_rgb"]

# chapter 3 (behaviour-clustering IRL): the 15 x 15 grid experts, the grid driving task and the
# continuous highway simulator
from ltlrl.envs import driving, experts, highway  # noqa: E402
from ltlrl.envs.driving import driving_task  # noqa: E402
from ltlrl.envs.highway import highway_task  # noqa: E402

__all__ += ["driving", "driving_task", "experts", "highway", "highway_task"]

# continuous chapter-4 world (a 2-D point robot)
from ltlrl.envs.point_robot import PointRobotEnv, discretise  # noqa: E402

if "ltlrl/PointRobot-v0" not in _gym.registry:
    _gym.register(id="ltlrl/PointRobot-v0", entry_point="ltlrl.envs.point_robot:PointRobotEnv",
                  max_episode_steps=200)

__all__ += ["PointRobotEnv", "discretise"]
