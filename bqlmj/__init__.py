"""bqlmj: Backward Q-learning (Wang, Li & Lin 2013) on exact equations and MuJoCo physics.

``import bqlmj`` registers the paper's tasks with Gymnasium:
``bqlmj/CartPole-v0`` (Example 3), ``bqlmj/MountainCar-v0`` (Example 2) and
``bqlmj/CliffWalk-v0`` (Example 1).
"""

import gymnasium

__version__ = "0.1.0"

gymnasium.register("bqlmj/CartPole-v0", entry_point="bqlmj.tasks.cartpole:CartPoleEnv",
                   vector_entry_point="bqlmj.tasks.vector:CartPoleVectorEnv", max_episode_steps=120_000)
gymnasium.register("bqlmj/MountainCar-v0", entry_point="bqlmj.tasks.mountaincar:MountainCarEnv",
                   vector_entry_point="bqlmj.tasks.vector:MountainCarVectorEnv", max_episode_steps=2500)
gymnasium.register("bqlmj/CliffWalk-v0", entry_point="bqlmj.tasks.cliffwalk:CliffWalkEnv")
