"""Primitive actions of the Puma: small command-line programs over the RSI.

Each is run by the Puma PN Task Server as a Unix command (paper IV.B),
``python -m robot_sim.actions.<name> ...``, reports its events and its end
as JSON lines on stdout (docs/taskserver-protocol.md)::

    {"event": "at_object"}
    {"progress": 0.5, "message": "descending"}
    {"status": "success", "cost": 1.9}

and exits 0 (success: specification met), 1 (failure: not fully met,
execution may proceed) or 2 (error: recovery needed — fault, timeout, limit,
nothing grasped, driver unreachable). SIGTERM (cancel) stops the robot and
exits 143 without a status line. Cost is the simulated time the action took
(seconds), except locate_object whose cost is the number of pictures (the
paper's cost measure, section III).

| module | events |
| --- | --- |
| ``locate_object --pictures N`` | object_located / object_not_found |
| ``approach`` | at_object / fault |
| ``grasp`` | grasped / grasp_missed |
| ``move_to_pose --target place`` | at_place (``--event``) / fault |
| ``release`` | released |
| ``home [--recover]`` | at_home / fault |
| ``move_joints --q ...`` | at_joints (``--event``) / fault |
"""
