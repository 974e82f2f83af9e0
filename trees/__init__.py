"""The mission behaviour tree, built from the config by one factory."""
