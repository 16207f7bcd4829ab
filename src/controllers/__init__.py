"""Controller registry: config ``mac`` -> multi-agent controller class."""
from controllers.basic_controller import BasicMAC

REGISTRY = {"basic_mac": BasicMAC}
