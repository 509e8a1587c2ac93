"""The arm domain: execution mistakes of a simulated robot arm (the stand-in for BridgeData V2).

A Franka Panda at a table picks the food up and puts it in a bowl; some
executions have one planted mistake (:mod:`timid.sim.arm.script`). Frame
labels come from the simulated contacts and object states
(:mod:`timid.sim.arm.labels`). The dataset ``<profile>-arm`` has the robot
data's layout and manifest (:mod:`timid.sim.arm.generate`), task ``grasp``.
"""
