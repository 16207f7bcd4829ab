"""FACMAC's sampling prey (envs.mpe.facmac_prey) in hand-built situations, both variants."""
from __future__ import annotations

import numpy as np
import pytest

from envs.mpe.facmac_prey import prey_force

PREY_SIZE, PRED_SIZES = 0.05, np.full(3, 0.075)
FAR = (5.0, 5.0)


def force(prey, predators, variant, seed=0, sizes=PRED_SIZES):
    return prey_force(np.array(prey, float), PREY_SIZE, np.array(predators, float), sizes,
                      np.random.default_rng(seed), variant)


@pytest.mark.parametrize("seed", range(5))
def test_facmac_prey_runs_directly_away_from_a_nearby_predator(seed):
    u = force((0.0, 0.0), [(0.3, 0.0), FAR, (-5.0, 5.0)], "facmac", seed)
    # The best of 100 points of the unit disc, scored by distance from (0.3, 0): close to (-1, 0).
    assert u[0] < -0.8 and abs(u[1]) < 0.5
    assert np.linalg.norm(u) <= 1.0


def test_facmac_prey_scores_only_the_nearest_predator():
    # The far predator on the left does not matter: the prey flees the near one on its right...
    assert force((0.0, 0.0), [(0.3, 0.0), (-1.5, 0.0), FAR], "facmac")[0] < -0.8
    # ...and runs towards a far one when that is the way away from the nearest.
    assert force((0.0, 0.0), [(-0.3, 0.0), (1.5, 0.0), FAR], "facmac")[0] > 0.8


def test_facmac_prey_never_picks_a_point_touching_a_predator():
    predators = np.array([(0.3, 0.0), (-0.9, 0.0), (-0.8, 0.1)])
    for seed in range(20):
        u = force((0.0, 0.0), predators, "facmac", seed)
        assert np.all(np.linalg.norm(u - predators, axis=1) >= PREY_SIZE + PRED_SIZES)


def test_no_kept_candidate_means_no_force():
    # A predator so large that it touches every candidate: FACMAC keeps none.
    assert np.array_equal(force((0.0, 0.0), [(0.5, 0.0), FAR, FAR], "facmac", sizes=np.array([2.0, 0.075, 0.075])),
                          np.zeros(2))
    # Predators 0 and 1 far from the centre predator, and the last one too small to touch the
    # centre's candidates: JaxMARL keeps none.
    assert np.array_equal(force((0.0, 0.0), [FAR, (-5.0, 5.0), (0.0, 0.0)], "jaxmarl",
                                sizes=np.array([0.075, 0.075, -1.0])), np.zeros(2))


def test_jaxmarl_prey_samples_around_the_last_predator_and_steers_into_a_predator():
    # Centre: predator 2 at the origin. Predator 1 (large, so that candidates surely reach it)
    # lies within reach; predator 0, the reference, far on the opposite side.
    heading = np.array([np.cos(2.0), np.sin(2.0)])
    predators = np.array([-5.0 * heading, 0.6 * heading, (0.0, 0.0)])
    sizes = np.array([0.075, 0.3, 0.075])
    for seed in range(10):
        u = force((3.0, -3.0), predators, "jaxmarl", seed, sizes)
        # Kept: points touching predator 1 or 2; farthest from predator 0 are those on predator 1.
        assert np.linalg.norm(u - predators[1]) < sizes[1] + sizes[2]
        # The prey's own position plays no part.
        np.testing.assert_array_equal(u, force((-0.7, 0.2), predators, "jaxmarl", seed, sizes))


def test_jaxmarl_prey_with_no_predator_near_the_last_takes_a_short_step_away_from_predator_0():
    u = force((0.0, 0.0), [(-2.0, 0.0), (2.0, 2.0), (0.0, 0.0)], "jaxmarl")
    assert 0.0 < np.linalg.norm(u) < 0.15 and u[0] > 0


def direction(u):
    return np.arctan2(u[1], u[0]) % (2 * np.pi)


def test_jaxmarl_angles_stop_at_pi_sqrt2_so_its_prey_cannot_head_straight_down():
    seeds = range(40)
    # FACMAC: the nearest predator is straight above, so the prey heads down (3 pi / 2 = 4.71).
    facmac = np.array([direction(force((0.0, 0.0), [(0.0, 0.3), FAR, FAR], "facmac", s)) for s in seeds])
    assert abs(np.mean(facmac) - 1.5 * np.pi) < 0.15
    assert np.mean(facmac > np.pi * np.sqrt(2)) > 0.4
    # JaxMARL: predator 0 straight above the centre, yet no direction beyond pi * sqrt(2) (4.44)
    # is ever drawn.
    jaxmarl = np.array([direction(force((0.0, 0.0), [(0.0, 2.0), (2.0, 2.0), (0.0, 0.0)], "jaxmarl", s))
                        for s in seeds])
    assert np.all(jaxmarl <= np.pi * np.sqrt(2) + 1e-9)


def test_same_generator_state_same_force_and_unknown_variant_rejected():
    a = force((0.1, 0.2), [(0.3, 0.0), (0.0, 0.4), FAR], "facmac", seed=3)
    np.testing.assert_array_equal(a, force((0.1, 0.2), [(0.3, 0.0), (0.0, 0.4), FAR], "facmac", seed=3))
    assert not np.array_equal(a, force((0.1, 0.2), [(0.3, 0.0), (0.0, 0.4), FAR], "facmac", seed=4))
    with pytest.raises(ValueError, match="variant must be one of \\['jaxmarl', 'facmac'\\], got 'peng'"):
        force((0.0, 0.0), [FAR, FAR, FAR], "peng")
