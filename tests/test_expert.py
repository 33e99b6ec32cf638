"""The expert: it keeps moving outside frozen boards, frozen boards are exact, seeds part ways, and
labels are fresh decisions whoever acts (what DAgger needs)."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from lerobot_swinplus.game.expert import mspacman_ram as ram_map
from lerobot_swinplus.game.expert.episodes import (
    EXPERT,
    NOISE,
    POLICY,
    expert_actor,
    labelled_actor,
    make_env,
    run_episode,
)
from lerobot_swinplus.game.expert.planner import LookaheadPlanner

# The intro holds the board for ~60 decisions; 400 decisions include real play and usually a death.
STEPS = 400


def _player(env) -> tuple[int, int]:
    ram = env.ale.getRAM()
    return int(ram[ram_map.PLAYER_X]), int(ram[ram_map.PLAYER_Y])


@pytest.mark.parametrize("seed", [0, 7])
def test_the_player_moves_outside_frozen_boards(seed: int) -> None:
    """The old planner pressed into a wall for up to 88 decisions in a row (45 % of an episode's
    decisions had the player still); outside frozen boards the expert now keeps the player moving."""
    env = make_env()
    before = _player(env)
    still, labelled, run, longest = 0, 0, 0, 0
    for d in run_episode(env, expert_actor(LookaheadPlanner(), seed), seed, STEPS):
        after = _player(env)
        if d.label is not None:
            labelled += 1
            moved = after != before
            still += not moved
            run = 0 if moved else run + 1
            longest = max(longest, run)
        before = after
    env.close()
    assert labelled > 200
    assert still / labelled < 0.08, f"{still}/{labelled} labelled decisions left the player still"
    assert longest <= 5, f"the player stood still for {longest} labelled decisions in a row"


def test_frozen_boards_are_exactly_the_states_no_action_changes() -> None:
    """A None label means every button leads to the same emulator RAM after this decision (the next
    decision's press is that decision's own)."""
    env = make_env(repeat_action_probability=0.0)
    probe = LookaheadPlanner()  # its private emulator tries the four buttons from each state
    act = expert_actor(LookaheadPlanner(), 0)
    obs, _ = env.reset(seed=0)
    frozen = labelled = 0
    for _ in range(120):
        state = env.ale.cloneState()
        choice = act(env, obs["pixels"])
        if choice.label is None:
            frozen += 1
            outcomes = set()
            for button in probe._actions:
                probe.ale.restoreState(state)
                probe.ale.act(button)
                outcomes.add(probe.ale.getRAM().tobytes())
            assert len(outcomes) == 1
        else:
            labelled += 1
        obs, *_ = env.step(choice.action)
    env.close()
    assert frozen >= 50 and labelled >= 30  # the intro, then play


def _labelled_screens(seed: int, steps: int, noise: float = 0.0) -> list[np.ndarray]:
    from lerobot_swinplus.game.record_plan import noop_frames_for

    env = make_env()
    actor = labelled_actor(LookaheadPlanner(), seed, noise=noise)
    decisions = run_episode(env, actor, seed, steps, noop_frames=noop_frames_for(seed, 30))
    screens = [d.screen for d in decisions if d.label is not None]
    env.close()
    return screens


def test_two_seeds_give_different_first_decisions() -> None:
    """The recorder's no-op start puts the decisions of seeds 0 and 2 in different phases of the game's
    frames: their very first labelled screens differ, and no screen of one is a screen of the other."""
    from lerobot_swinplus.game.record_plan import noop_frames_for

    assert noop_frames_for(0, 30) % 4 != noop_frames_for(2, 30) % 4
    a, b = _labelled_screens(0, 100), _labelled_screens(2, 100)
    assert min(len(a), len(b)) >= 30
    assert not np.array_equal(a[0], b[0])
    seen = {s.tobytes() for s in a}
    assert not any(s.tobytes() in seen for s in b)


def test_episodes_of_the_same_phase_part_ways_early() -> None:
    """Seeds 0 and 1 share a phase, so their first labelled screen is the same (the intro ignores all
    input); exploration noise and seeded tie-breaks part them within a few decisions, where the old
    deterministic expert replayed one episode for 204-543 decisions."""
    from dataset_tools.agc_overlap import common_prefix
    from lerobot_swinplus.game.record_plan import noop_frames_for

    assert noop_frames_for(0, 30) % 4 == noop_frames_for(1, 30) % 4
    a, b = (_labelled_screens(s, 160, noise=0.1) for s in (0, 1))
    n = common_prefix([s.tobytes() for s in a], [s.tobytes() for s in b])
    assert 1 <= n < 30


def test_labels_are_fresh_decisions_whoever_acts() -> None:
    """DAgger's contract: while another agent presses, every label equals what a planner that has seen
    nothing of the episode decides for that exact state (given the same tie-break draws)."""
    env = make_env(repeat_action_probability=0.0)
    planner = LookaheadPlanner()
    act = labelled_actor(planner, 5, other=lambda screen: 3, beta=0.4)  # the other agent presses DOWN
    obs, _ = env.reset(seed=5)
    scratch = make_env(repeat_action_probability=0.0)
    scratch.reset(seed=5)
    actors, compared = [], 0
    for _ in range(160):
        state = env.ale.cloneState()
        fresh = LookaheadPlanner()
        fresh._rng = copy.deepcopy(planner._rng)
        choice = act(env, obs["pixels"])
        scratch.ale.restoreState(state)
        label = fresh.choose(scratch.ale, scratch.render())
        if choice.label is not None and label is not None:
            assert label == choice.label
            compared += 1
        if choice.actor == POLICY:
            assert choice.action == 3
        actors.append(choice.actor)
        obs, *_ = env.step(choice.action)
    env.close()
    scratch.close()
    assert compared > 60
    assert actors.count(POLICY) > 40 and actors.count(EXPERT) > 40


def test_beta_one_equals_plain_expert_play() -> None:
    plain, dagger = [], []
    for out, kw in ((plain, {}), (dagger, {"other": lambda screen: 0, "beta": 1.0})):
        env = make_env()
        for d in run_episode(env, labelled_actor(LookaheadPlanner(), 3, **kw), 3, 120):
            out.append((d.action, d.label, d.actor, d.screen.tobytes()))
        env.close()
    assert plain == dagger


def test_noise_presses_random_buttons_and_keeps_expert_labels() -> None:
    env = make_env()
    decisions = list(run_episode(env, labelled_actor(LookaheadPlanner(), 2, noise=0.5), 2, 150))
    env.close()
    noisy = [d for d in decisions if d.actor == NOISE]
    assert 40 < len(noisy) < 110
    assert any(d.label is not None and d.action != d.label for d in noisy)
    assert all(d.action == d.label for d in decisions if d.actor == EXPERT and d.label is not None)


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="beta"):
        labelled_actor(LookaheadPlanner(), 0, beta=0.5)  # nobody else to act
    with pytest.raises(ValueError, match="noise"):
        labelled_actor(LookaheadPlanner(), 0, noise=1.5)


def test_the_expert_plays_the_same_game_whatever_the_observation_pools() -> None:
    """The planner reads the emulator's last frame, not the pooled observation: its labels, and so the
    baseline games (whose cache key leaves `max_pool_frames` out), are the same for 1 and 2 frames."""
    games = []
    for pool in (1, 2):
        env = make_env(max_pool_frames=pool)
        decisions = list(run_episode(env, expert_actor(LookaheadPlanner(), seed=3), seed=3, max_steps=120))
        games.append([(d.label, d.action, d.reward) for d in decisions])
        env.close()
    assert games[0] == games[1]
