"""Agent registry: config ``agent`` -> network class."""
from modules.agents.rnn_agent import RNNAgent

REGISTRY = {"rnn": RNNAgent}
