"""The ``edge-agent`` commands, one module each; every module defines ``register(app)``."""
