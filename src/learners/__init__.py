"""Learner registry: config ``learner`` -> class ``(mac, scheme, logger, args)``."""
from learners.q_learner import QLearner

REGISTRY = {"q_learner": QLearner}
