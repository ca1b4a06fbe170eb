"""The HTTP API: routers per noun (routes/) and their shared dependencies (deps.py)."""
