"""What ended each life: the catch found in the RAM, the three causes, the report's section."""

from __future__ import annotations

import numpy as np

from lerobot_swinplus.game.expert.mspacman_ram import MOVING_BYTES, PLAYER_HEADING, PLAYER_X
from lerobot_swinplus.game.life_ends import STALL_DECISIONS, life_ends, summarise
from lerobot_swinplus.jobs.report import _life_end_lines


class Game:
    """A synthetic episode log: per decision the lives, the RAM (player x moving, a heading) and rewards."""

    def __init__(self) -> None:
        self.lives: list[int] = []
        self.ram: list[np.ndarray] = []
        self.rewards: list[float] = []
        self.x = 0
        self.left = 3

    def play(self, n: int, heading: list[int] | int = 1, reward_every: int = 0) -> None:
        headings = heading if isinstance(heading, list) else [heading] * n
        for i in range(n):
            self.x = (self.x + 1) % 200
            self._decision(headings[i], 10.0 if reward_every and i % reward_every == 0 else 0.0)

    def die(self, frozen: int = 19) -> None:
        """The death animation: nothing moves for `frozen` decisions, then `lives` drops."""
        for _ in range(frozen):
            self._decision(self.ram[-1][PLAYER_HEADING], 0.0)
        self.left -= 1
        self._decision(self.ram[-1][PLAYER_HEADING], 0.0)

    def pause(self, frozen: int = 29) -> None:
        """The wait before a life's first move: nothing moves for `frozen` decisions."""
        for _ in range(frozen):
            self._decision(self.ram[-1][PLAYER_HEADING], 0.0)

    def _decision(self, heading: int, reward: float) -> None:
        ram = np.zeros(128, np.uint8)
        ram[PLAYER_X] = self.x
        ram[PLAYER_HEADING] = heading
        self.ram.append(ram)
        self.lives.append(self.left)
        self.rewards.append(reward)

    def log(self, finished: bool = True) -> dict[str, np.ndarray]:
        return {
            "lives": np.asarray(self.lives, np.int8),
            "ram": np.stack(self.ram),
            "rewards": np.asarray(self.rewards, np.float32),
            "finished": np.asarray(finished),
        }


def test_three_lives_three_causes() -> None:
    g = Game()
    g.play(100, reward_every=5)  # scoring up to the catch
    catch_1 = len(g.lives)
    g.die()
    g.play(30, reward_every=3)
    g.play(STALL_DECISIONS + 10)  # then nothing to eat: stalled
    catch_2 = len(g.lives)
    g.die()
    g.play(50, reward_every=2)
    g.play(20, heading=[1, 3] * 10, reward_every=7)  # back and forth, still scoring now and then
    catch_3 = len(g.lives)
    g.die()
    ends = life_ends(g.log())
    assert [e["decision"] for e in ends] == [catch_1, catch_2, catch_3]
    assert [e["cause"] for e in ends] == ["caught while scoring", "stalled", "dithering"]
    assert ends[1]["idle"] >= STALL_DECISIONS and ends[2]["reversals"] >= 3
    assert ends[0]["lived"] == 100 and ends[0]["points"] == 200.0
    # The next life starts where `lives` drops (19 frozen decisions after the catch).
    assert ends[1]["lived"] == catch_2 - (catch_1 + 19)


def test_the_pause_before_a_life_moves_is_not_idle() -> None:
    """The ~29 frozen decisions after a death, when nobody can score, do not count towards a stall:
    a life that walks `STALL_DECISIONS - 10` playable decisions without points after that pause is
    caught while scoring, one that walks `STALL_DECISIONS + 10` is stalled."""
    g = Game()
    g.play(40, reward_every=4)
    g.die()
    g.pause()
    g.play(STALL_DECISIONS - 10)
    g.die()
    g.pause()
    g.play(STALL_DECISIONS + 10)
    g.die()
    ends = life_ends(g.log())
    assert [e["idle"] for e in ends[1:]] == [STALL_DECISIONS - 10, STALL_DECISIONS + 10]
    assert [e["cause"] for e in ends] == ["caught while scoring", "caught while scoring", "stalled"]
    # The life itself starts where `lives` drops: that decision, the pause, the walk.
    assert ends[1]["lived"] == 1 + 29 + STALL_DECISIONS - 10


def test_summary_and_report_section() -> None:
    g = Game()
    g.play(80, reward_every=4)
    g.die()
    g.play(90)
    summary = summarise({1000: g.log(finished=False), 1001: {"lives": np.zeros(0)}})
    assert summary["games"] == 1 and summary["lives_lost"] == 1
    assert summary["games_to_the_step_limit"] == 1
    assert summary["per_game"] == {1000: ["caught while scoring"]}
    text = "\n".join(_life_end_lines(summary))
    assert "| caught while scoring | 1 | 100% | 80 | 200 |" in text and "1000 C" in text
    # Logs written before the RAM was logged give no section.
    assert summarise({1001: {"lives": np.zeros(0)}}) is None and _life_end_lines(None) == []
    assert MOVING_BYTES[0] == PLAYER_X  # the synthetic games move the byte the catch is read from
