"""Agent registry: config ``agent`` -> network class."""
from modules.agents.ldsa_agent import LDSAAgent
from modules.agents.option_rnn_agent import OptionRNNAgent
from modules.agents.rnn_agent import RNNAgent

REGISTRY = {"rnn": RNNAgent, "option_rnn": OptionRNNAgent, "ldsa": LDSAAgent}
