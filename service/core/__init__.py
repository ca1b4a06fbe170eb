"""Service core: the settings object."""
