"""The headless simulator: a simulated TurtleBot4 behind the ``behaviours.robot.Robot`` port.

Modules (all sim time, SI units, map frame unless named otherwise):

* ``backend``  -- :class:`SimBackend` (the Robot; ``step()`` advances ``params.dt``)
* ``params``   -- :class:`SimParams` and its parts (base, odometry, lidar, camera, nav, ...)
* ``world``    -- walls/cones/obstacles: contact, lidar ray casting, line of sight
* ``kinematics`` -- differential drive limits, noisy wheel odometry
* ``lidar``    -- 2D scans (walls and obstacles; cones are below the scan plane)
* ``camera``   -- geometric OAK-D -> detections -> perception pipeline -> gate observations
* ``rendered_camera`` -- rendered OAK-D images -> the real detector pipeline -> gate observations
* ``render``   -- the RGB-D renderer of the sim world
* ``nav``      -- navigation server with Nav2 NavigateToPose semantics
* ``local_obstacles`` -- lidar clusters (moving obstacles) and the local obstacle layer
* ``localizer`` -- the Localizer hook and the 'truth' localization mode
* ``run``      -- the mission loop (owned by the mission runner)
"""
