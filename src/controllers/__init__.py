"""Controller registry: config ``mac`` -> multi-agent controller class."""
from controllers.basic_controller import BasicMAC
from controllers.ldsa_controller import LDSAMAC
from controllers.option_controller import OptionMAC

REGISTRY = {"basic_mac": BasicMAC, "option_mac": OptionMAC, "ldsa_mac": LDSAMAC}
