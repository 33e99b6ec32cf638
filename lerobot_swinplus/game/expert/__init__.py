"""The experts (demonstrations, evaluation baseline) and a random agent: Ms. Pac-Man's maze planner
(`planner.py`) and the reward look-ahead of Space Invaders, Q*bert and Video Pinball
(`reward_lookahead.py`)."""

from .episodes import (
    EXPERT_GAMES,
    Decision,
    game_task,
    make_expert,
    play_expert_episode,
    play_random_episode,
    run_episode,
)
from .planner import LookaheadPlanner
from .reward_lookahead import RewardLookahead

__all__ = [
    "EXPERT_GAMES",
    "Decision",
    "LookaheadPlanner",
    "RewardLookahead",
    "game_task",
    "make_expert",
    "play_expert_episode",
    "play_random_episode",
    "run_episode",
]
