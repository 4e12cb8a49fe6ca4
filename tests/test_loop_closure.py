"""A take whose targets come back comes back to the same pose: loops close, the pole decides the swivel.

Before, every frame's FABRIK started from the previous frame's answer, which drifts in the
chain's null space (the knee's swivel about the hip→foot line, a tail's curl, the thigh's
twist); a take whose targets all return to rest ended 0.3–1.1 % of the diagonal off its
first frame, and a glTF player looping it popped. Now:

- with a pole, the answer is turned onto the pole once more at the end, at the rest pose's
  angle from it (``pole_angle``, :meth:`ik.Chain.bend_angle`): the swivel is the pole's,
  whatever the start, and the rest pose is the answer at rest;
- a chain whose target is back on its rest effector lands on its rest pose exactly when the
  previous frame explains that move (no jump), not merely within its tolerance of it;
- the default rig's legs have poles, as ``rigkit init`` gives a character's.

Left: a chain without a pole (a tail, a spine) can still end a take in another
configuration of its null space; it lands on rest when that is no jump.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ik import BallSocket, Chain, Hinge, IKResult, Tree
from ik.fabrik import bend_angle, turn_to_pole
from rigkit.rig import Rig, RigSpec, default_rig
from rigkit.rig.limbs import starter_rig_toml
from support.models import load_model


def _leg() -> Chain:
    """A knee bent slightly out of its pole's plane at rest, with a hinge."""
    points = [[0.0, 1.0, 0.0], [0.05, 0.5, 0.02], [0.0, 0.0, 0.0]]
    return Chain(points, constraints={1: Hinge((0.37, 0.0, -0.93), (-2.5, 2.5))})


def test_turn_to_pole_and_bend_angle_are_inverse_and_keep_lengths_and_end():
    rng = np.random.default_rng(4)
    for _ in range(50):
        p = np.cumsum(rng.normal(size=(int(rng.integers(3, 7)), 3)), axis=0)
        pole = rng.normal(size=3) * 3.0
        length = float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())
        angle = float(rng.uniform(-math.pi, math.pi))
        q = p.copy()
        turn_to_pole(q, p[0].copy(), pole, length, angle)
        got = bend_angle(q, p[0].copy(), pole, length)
        assert abs(math.remainder(got - angle, 2 * math.pi)) < 1e-9
        np.testing.assert_allclose(
            np.linalg.norm(np.diff(q, axis=0), axis=1), np.linalg.norm(np.diff(p, axis=0), axis=1)
        )
        np.testing.assert_array_equal(q[[0, -1]], p[[0, -1]])
    straight = np.arange(4.0)[:, None] * [0.0, 1.0, 0.0]
    assert bend_angle(straight, np.zeros(3), np.array([1.0, 0.0, 0.0]), 3.0) == 0.0  # no bend: no angle
    assert bend_angle(straight, np.zeros(3), np.array([0.0, 2.0, 0.0]), 3.0) == 0.0  # pole on the line


def test_the_pole_decides_the_swivel_whatever_the_warm_start():
    leg = _leg()
    pole = np.array([1.0, 0.5, 0.0])
    angle = leg.bend_angle(pole)
    target = np.array([0.1, 0.2, 0.3])
    cold = leg.solve(target, pole=pole, pole_angle=angle)
    assert cold.reached
    for swivel in (-2.0, -0.5, 0.7, 2.5):  # starts whose knees point elsewhere
        start = cold.positions.copy()
        turn_to_pole(start, start[0].copy(), pole, leg.length, angle + swivel)
        warm = leg.solve(target, pole=pole, pole_angle=angle, initial=start)
        assert warm.reached
        np.testing.assert_allclose(warm.positions, cold.positions, rtol=0, atol=1e-9 * leg.length)
    assert abs(leg.bend_angle(pole, cold.positions) - angle) < 1e-9


def test_in_a_tree_too_the_pole_decides_the_swivel_whatever_the_warm_start():
    # a hip chain and a limited leg hanging from it: a warm start that already reaches
    # runs no stage, so only the final turn can bring the knee back onto its pole
    hip = Chain([[0.0, 1.6, 0.0], [0.0, 1.3, 0.0], [0.0, 1.0, 0.0]])
    leg = Chain(
        [[0.0, 1.0, 0.0], [0.05, 0.5, 0.02], [0.0, 0.0, 0.0]],
        constraints={0: BallSocket((1.2, 1.2)), 1: Hinge((0.37, 0.0, -0.93), (-2.5, 2.5))},
    )
    tree = Tree([hip, leg], parents=[None, 0])
    pole = np.array([1.0, 0.5, 0.0])
    angle = leg.bend_angle(pole)
    target = np.array([0.1, 0.2, 0.3])
    cold = tree.solve({1: target}, poles={1: pole}, pole_angles={1: angle})
    assert cold.reached
    assert abs(math.remainder(leg.bend_angle(pole, cold.results[1].positions) - angle, 2 * math.pi)) < 1e-9
    for swivel in (-0.6, -0.2, 0.3, 0.7):  # starts whose knees point elsewhere, still within the limits
        p = cold.results[1].positions.copy()
        turn_to_pole(p, p[0].copy(), pole, leg.length, angle + swivel)
        start = IKResult(leg, p, 0.0, 0, True, np.array(cold.results[1].twist), cold.results[1].base)
        warm = tree.solve({1: target}, poles={1: pole}, pole_angles={1: angle}, initial=(cold.results[0], start))
        assert warm.reached
        got = leg.bend_angle(pole, warm.results[1].positions)
        assert abs(math.remainder(got - angle, 2 * math.pi)) < 1e-9, swivel
        np.testing.assert_allclose(
            np.linalg.norm(np.diff(warm.results[1].positions, axis=0), axis=1), leg.lengths, rtol=1e-12
        )


def test_the_rest_pose_is_the_answer_at_rest_when_its_knee_is_off_the_pole():
    leg = _leg()
    pole = np.array([1.0, 0.5, 0.0])  # not in the rest knee's plane
    angle = leg.bend_angle(pole)
    assert abs(angle) > 0.1
    drifted = leg.positions.copy()
    turn_to_pole(drifted, drifted[0].copy(), pole, leg.length, angle + 0.4)
    back = leg.solve(leg.positions[-1], pole=pole, pole_angle=angle, initial=drifted)
    np.testing.assert_allclose(back.positions, leg.positions, rtol=0, atol=1e-9 * leg.length)
    # at angle 0 it would bend toward the pole instead: the rest pose is not kept
    moved = leg.solve(leg.positions[-1], pole=pole, initial=drifted)
    assert np.abs(moved.positions - leg.positions).max() > 1e-3


def test_a_pole_angle_needs_a_pole_and_a_finite_value():
    leg = _leg()
    with pytest.raises(Exception, match="give the pole too"):
        leg.solve([0.1, 0.2, 0.3], pole_angle=0.5)
    with pytest.raises(Exception, match="finite"):
        leg.solve([0.1, 0.2, 0.3], pole=[1.0, 0.5, 0.0], pole_angle=float("nan"))


def _closure(rig: Rig) -> tuple[float, float]:
    frames = rig.bake()
    p = frames.positions
    diag = float(np.linalg.norm(p[0].max(axis=0) - p[0].min(axis=0)))
    targets_back = float(np.abs(frames.targets[-1] - frames.targets[0]).max()) / diag
    return float(np.abs(p[-1] - p[0]).max()) / diag, targets_back


@pytest.mark.parametrize("name", ["CesiumMan.glb", "RiggedFigure.glb", "Fox.glb", "RiggedSimple.glb"])
def test_a_starter_take_whose_targets_come_back_closes_its_loop(name: str):
    character = load_model(name)
    rig = Rig(character, RigSpec.from_toml(starter_rig_toml(character, None)))
    gap, targets_back = _closure(rig)
    assert targets_back < 1e-12  # the starter takes end where they begin
    assert gap < 1e-9, f"{name}: the last frame is {gap:.3g} of the diagonal off the first"  # was 0.3-1.1 %


def test_the_default_take_closes_its_loop():
    rig = default_rig(0.25)
    assert all(b.pole is not None for b in rig.bindings if "leg" in b.name)
    gap, targets_back = _closure(rig)
    assert targets_back < 1e-12
    assert gap < 1e-9, gap  # was 0.8 % of the diagonal (a front leg's knee swivel)


def test_a_chain_back_on_its_rest_target_lands_on_rest_exactly():
    rig = default_rig(0.25)
    b = rig.binding("front_leg_L")
    rest = rig.pose()
    up = np.array([0.0, 1e-3 * b.chain.length, 0.0])
    near = rig.pose({"front_leg_L": b.rest_effector + up}, warm=rest)
    assert not np.array_equal(near.positions, rest.positions)
    back = rig.pose({"front_leg_L": b.rest_effector}, warm=near)
    np.testing.assert_array_equal(back.positions, rest.positions)  # not merely within tolerance
