"""The operator screen: a local page for the cab's touch panel, served by the agent."""

from edge_agent.operator_screen.server import OperatorScreen, ScreenAgent, ScreenError

__all__ = ["OperatorScreen", "ScreenAgent", "ScreenError"]
