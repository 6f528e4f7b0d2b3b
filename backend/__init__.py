"""rtm: Petri net models of robotic tasks (Milutinovic and Lima's RTM, see docs/)."""

__version__ = "0.1.0"
