"""Mixer registry: config ``mixer`` -> class ``(n_agents, state_dim, args)``."""
from modules.mixers.qmix import QMixer
from modules.mixers.vdn import VDNMixer
from modules.mixers.vdn_state import VDNStateMixer

REGISTRY = {"qmix": QMixer, "vdn": VDNMixer, "vdn_state": VDNStateMixer}
