"""ASGI middleware of the server (registered in server/app.py)."""
