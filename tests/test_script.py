"""The phase engine (experts/script.py): succession, gates, timeouts, hand-off rules, gripper blends."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from mink.lie import SE3

from experts.script import Phase, Script

DT = 0.1


@dataclass
class State:
    x: float = 0.0  # where the "object" is (m along world x)
    ready: bool = False


def at(x: float) -> SE3:
    return SE3.from_translation(np.array([x, 0.0, 0.0]))


def run(script: Script, state: State, ticks: int, t0: float = 0.0) -> list[tuple[str, float, float]]:
    """(phase, x of the TCP command, gripper) per tick."""
    out = []
    for k in range(ticks):
        pose, gripper = script.command(t0 + k * DT, state)
        out.append((script.phase, float(pose.translation()[0]), gripper))
    return out


def test_phases_follow_each_other_and_the_last_one_never_ends() -> None:
    phases = [Phase("a", 0.2, lambda s: at(1.0), 0.0), Phase("b", 0.2, lambda s: at(2.0), 1.0)]
    trace = run(Script(phases, at(0.0)), State(), 8)
    assert [p for p, _, _ in trace] == ["a", "a", "b", "b", "b", "b", "b", "b"]
    assert trace[-1][1] == pytest.approx(2.0)


def test_until_gates_the_end_and_timeout_overrides_it() -> None:
    state = State()
    gated = Script([Phase("a", 0.1, lambda s: at(1.0), 0.0, until=lambda s: s.ready), Phase("b", 0.1, None, 0.0)],
                   at(0.0))
    assert [p for p, _, _ in run(gated, state, 5)] == ["a"] * 5
    state.ready = True
    assert gated.command(0.5, state) and gated.phase == "b"
    timed = Script([Phase("a", 0.1, lambda s: at(1.0), 0.0, until=lambda s: False, timeout=0.25),
                    Phase("b", 0.1, None, 0.0)], at(0.0))
    assert [p for p, _, _ in run(timed, State(), 5)] == ["a", "a", "a", "b", "b"]  # 0.3 > 0.25


def test_next_names_the_successor_and_goto_jumps() -> None:
    phases = [Phase("a", 0.1, lambda s: at(1.0), 0.0, next="c"), Phase("b", 0.1, lambda s: at(5.0), 0.0),
              Phase("c", 0.1, lambda s: at(3.0), 0.0)]
    script = Script(phases, at(0.0))
    assert [p for p, _, _ in run(script, State(), 3)] == ["a", "c", "c"]
    script.goto("b", 0.3, State())
    assert script.phase == "b" and script.elapsed(0.5) == pytest.approx(0.2)


def test_live_targets_follow_the_state_and_frozen_ones_do_not() -> None:
    state = State(x=1.0)
    live = Script([Phase("a", 0.0, lambda s: at(s.x), 0.0)], at(0.0))
    frozen = Script([Phase("a", 0.0, lambda s: at(s.x), 0.0, live=False)], at(0.0))
    for script in (live, frozen):
        script.command(0.0, state)
    state.x = 2.0
    assert live.command(0.1, state)[0].translation()[0] == pytest.approx(2.0)
    assert frozen.command(0.1, state)[0].translation()[0] == pytest.approx(1.0)


def test_target_none_keeps_the_outgoing_target_and_duration_may_depend_on_it() -> None:
    phases = [Phase("a", 0.1, lambda s: at(4.0), 0.0),
              Phase("b", lambda s, target: target.translation()[0], None, 0.0)]
    script = Script(phases, at(0.0))
    run(script, State(), 2)
    assert script.phase == "b" and script.duration == pytest.approx(4.0)
    assert script.target.translation()[0] == pytest.approx(4.0)


@pytest.mark.parametrize("handoff", ["command", "segment"])
def test_handoff_rules(handoff: str) -> None:
    # The object jumps on the tick phase "a" ends: "command" starts "b" where the last command was,
    # "segment" where the outgoing path is now, with its target re-read (the new object position).
    state = State(x=1.0)
    phases = [Phase("a", 0.2, lambda s: at(s.x), 0.0), Phase("b", 1.0, lambda s: at(9.0), 0.0)]
    script = Script(phases, at(0.0), handoff=handoff)
    run(script, state, 2)
    last = script.pose.translation()[0]
    state.x = 3.0
    script.command(0.2, state)
    start = script.start_pose.translation()[0]
    assert start == pytest.approx(last if handoff == "command" else 3.0)


def test_gripper_blends_from_its_last_command() -> None:
    first = Phase("a", 0.1, lambda s: at(0.0), -1.0)
    blend = Script([first, Phase("b", 1.0, None, 1.0, gripper_s=0.4)], at(0.0), gripper=-1.0)
    grippers = [g for _, _, g in run(blend, State(), 7)]
    assert grippers[:2] == [-1.0, -1.0]  # a; then b's first tick still commands the old value
    assert -1.0 < grippers[2] < grippers[3] < 1.0 and grippers[6] == 1.0
    valve = Script([first, Phase("c", 1.0, None, 1.0, gripper_s=DT / 2)], at(0.0), gripper=-1.0)
    assert [g for _, _, g in run(valve, State(), 4)] == [-1.0, -1.0, 1.0, 1.0]  # switched a tick after entry
    at_once = Script([first, Phase("d", 1.0, None, 1.0)], at(0.0), gripper=-1.0)
    assert [g for _, _, g in run(at_once, State(), 3)] == [-1.0, 1.0, 1.0]


def test_unknown_handoff_is_refused() -> None:
    with pytest.raises(ValueError, match="handoff"):
        Script([Phase("a", 0.1, lambda s: at(0.0), 0.0)], at(0.0), handoff="teleport")
