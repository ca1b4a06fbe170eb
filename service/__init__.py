"""wavetank service: the CLI and the FastAPI application (nothing imports this package)."""
