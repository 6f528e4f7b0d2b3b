"""Peer tools the reachability benchmark compares against (pm4py, SNAKES).

Each adapter builds the same philosophers net as bench/netgen.py in the peer's
own data model and runs the peer's own reachability-graph construction.
"""
