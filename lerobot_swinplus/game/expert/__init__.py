"""A look-ahead Ms. Pac-Man expert (demonstrations, evaluation baseline) and a random agent."""

from .episodes import Decision, play_expert_episode, play_random_episode, run_episode
from .planner import LookaheadPlanner

__all__ = ["Decision", "LookaheadPlanner", "play_expert_episode", "play_random_episode", "run_episode"]
