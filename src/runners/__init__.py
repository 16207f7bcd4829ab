"""Runner registry: config ``runner`` -> class ``(args, logger)``."""
from runners.episode_runner import EpisodeRunner

REGISTRY = {"episode": EpisodeRunner}
