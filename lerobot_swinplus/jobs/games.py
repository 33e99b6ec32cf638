"""What the jobs (`swinplus-pipeline --game`, `swinplus-table4 --game`) need to know about each AGC game:
its ALE task, how its expert's demonstrations fit the budget, and the published scores a report sets
its own beside (docs/games.md)."""

from __future__ import annotations

from dataclasses import dataclass, replace

from dataset_tools.agc_errors import AgcInputError
from dataset_tools.agc_games import check_game
from dataset_tools.agc_layout import AGC_GAMES

from ..game.expert import EXPERT_GAMES, game_task
from .recipes import Recipe, merge_policy_args


@dataclass(frozen=True)
class Anchors:
    """Published scores (docs/games.md): Kanervisto et al. 2020's behaviour cloning on all AGC data, the
    AGC v2 human mean, and Dopamine's sticky-action DQN and IQN (200 M frames)."""

    bc: float
    human: float
    dqn: float
    iqn: float

    def line(self, title: str) -> str:
        return (
            f"Anchors ({title}): behaviour cloning on human AGC data {self.bc:,.1f} (Kanervisto et al. 2020); "
            f"the AGC human mean {self.human:,.0f}; sticky-action DQN {self.dqn:,.0f}, IQN {self.iqn:,.0f}."
        )


@dataclass(frozen=True)
class GameJob:
    """One game's facts for the jobs.

    Attributes:
        game: the AGC folder name.
        title: the game's name in reports.
        anchors: its published scores.
        episodes: expert episodes the default scale records (None: the scale's).
        record_max_steps: cap on decisions per recorded episode where the scale has none (None: to game
            over). The reward look-ahead takes ~40 ms a decision and survives long: Space Invaders'
            expert was alive after 1,500 decisions on both seeds measured.
        expert_max_steps: cap on the expert's baseline games (None: full games, like every other agent's).
        expert_episodes: the expert's baseline games by default (None: every evaluation seed).
        onpolicy_episodes: games of the on-policy agreement at the default scale (None: the scale's).
        eval_max_steps: cap on decisions per evaluation game where `--max-episode-steps` is not given
            (None: full games). It applies to the policy and the random agent alike.
        policy_args: `--policy.*` flags `swinplus-pipeline --game` trains with (merged by `for_game`,
            before the command line's; Table 4's cells keep their recipe's flags).
    """

    game: str
    title: str
    anchors: Anchors
    episodes: int | None = None
    record_max_steps: int | None = None
    expert_max_steps: int | None = None
    expert_episodes: int | None = None
    onpolicy_episodes: int | None = None
    eval_max_steps: int | None = None
    policy_args: tuple[str, ...] = ()

    @property
    def task(self) -> str:
        """The ALE v5 task lerobot-eval plays (`--env.task`)."""
        return game_task(self.game)

    def eval_steps(self, flag: int | None) -> int | None:
        """The cap on decisions per evaluation game: `--max-episode-steps` if given, else the game's."""
        return self.eval_max_steps if flag is None else flag

    def baseline_settings(self, agent: str, max_episode_steps: int | None) -> dict:
        """A baseline agent's game settings for `baseline_cache`: the game (none for Ms. Pac-Man, the
        default, so its keys stay those of the shipped table) and the cap on env steps, the expert's
        also `expert_max_steps`, whichever is lower."""
        settings = {} if self.game == "mspacman" else {"game": self.game}
        own = self.expert_max_steps if agent == "expert" else None
        caps = [c for c in (max_episode_steps, own) if c]
        return {**settings, "max_episode_steps": min(caps)} if caps else settings


LOOKAHEAD_RECORDING = dict(episodes=12, record_max_steps=1000, expert_max_steps=1000, expert_episodes=10)

GAMES: dict[str, GameJob] = {
    "mspacman": GameJob("mspacman", "Ms. Pac-Man", Anchors(773.8, 3041, 3402, 5218)),
    "spaceinvaders": GameJob(
        "spaceinvaders", "Space Invaders", Anchors(190.4, 635, 1794, 4530), **LOOKAHEAD_RECORDING
    ),
    # Q*bert's expert jumps on most of its decisions, and a jump in flight is a frozen board that only
    # costs its emulation: twice the episodes fit the recording's minutes and give its frames.
    "qbert": GameJob(
        "qbert", "Q*bert", Anchors(374.3, 3440, 10118, 16730), **LOOKAHEAD_RECORDING | {"episodes": 24}
    ),
    # Video Pinball's look-ahead takes ~90 ms a decision (nine classes, and a board that always listens),
    # twice Space Invaders': fewer and shorter recordings, and fewer on-policy games, fit the 25 minutes.
    # A game lasts until ALE's cap (27,000 decisions) if the ball is never launched, as with the first
    # policy, which pressed NOOP on every decision: the evaluation's games are cut (the random agent's
    # last 2,853 decisions on average). Its policy draws its press from the heads' softmax: by argmax it held
    # one press on a board that stood still (both flippers up under a cradled ball, or nudges on a tilted
    # table) until the cut, in 8 of 10 validation games (seeds 2000-2009, one checkpoint: argmax 3,775.2
    # +- 3,712.4, sampled 9,122.1 +- 8,920.2, paired difference +5,346.9 +- 3,266.0; docs/games.md).
    "pinball": GameJob(
        "pinball",
        "Video Pinball",
        Anchors(5075.9, 9876, 63406, 415833),
        **LOOKAHEAD_RECORDING
        | {"episodes": 8, "record_max_steps": 600, "onpolicy_episodes": 2, "eval_max_steps": 4000},
        policy_args=("--policy.action_selection=sample",),
    ),
    "revenge": GameJob("revenge", "Montezuma's Revenge", Anchors(0.0, 946, 0, 500)),
}
assert set(GAMES) == set(AGC_GAMES)


def for_game(recipe: Recipe, scale: str, facts: GameJob) -> Recipe:
    """`recipe` (of scale `scale`) fitted to the game: the default scale records the game's number of
    episodes and plays its on-policy games, and every scale without a cap on recorded decisions takes
    the game's. The game's `policy_args` replace the recipe's flags for the same fields (and the command
    line's replace both: `pipeline.cli.recipe_from`)."""
    if scale == "default" and facts.episodes is not None:
        recipe = replace(recipe, episodes=facts.episodes)
    if scale == "default" and facts.onpolicy_episodes is not None:
        recipe = replace(recipe, onpolicy_episodes=facts.onpolicy_episodes)
    if recipe.record_max_steps is None and facts.record_max_steps is not None:
        recipe = replace(recipe, record_max_steps=facts.record_max_steps)
    return replace(recipe, policy_args=merge_policy_args(recipe.policy_args, facts.policy_args))


def game_problem(game: str, agc_release: bool) -> str | None:
    """Why a job cannot run `game`, in one line, or None."""
    try:
        check_game(game)
    except AgcInputError as error:
        return str(error)
    if not agc_release and game not in EXPERT_GAMES:
        return (
            f"--game {game}: no expert plays it (its rewards lie too far apart for a look-ahead); "
            "train it from an AGC release with --agc-root"
        )
    return None
