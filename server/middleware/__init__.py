"""Pure ASGI middleware (runs before routing, authentication and body parsing)."""
