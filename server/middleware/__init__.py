"""ASGI middleware of the server, registered in server/app.py (body limits run first,
before routing, authentication and body parsing)."""
