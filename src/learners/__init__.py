"""Learner registry: config ``learner`` -> class ``(mac, logger, args)``."""
from learners.ldsa_learner import LDSALearner
from learners.option_q_learner import OptionQLearner
from learners.q_learner import QLearner

REGISTRY = {"q_learner": QLearner, "option_q_learner": OptionQLearner, "ldsa_learner": LDSALearner}
