"""ROS 2 recordings of simulated runs: ``run.mcap`` for Foxglove and ``ros2 bag``, and the live view.

- :mod:`mission.mcap.schemas`: the ``ros2msg`` schema texts (shipped in ``msgdefs/``, no ROS
  install needed) composed as rosbag2 stores them, and their RIHS01 type hashes;
- :mod:`mission.mcap.qos`: the offered QoS profiles of the recorded topics, as rosbag2 writes
  them into a channel's metadata;
- :mod:`mission.mcap.topics`: the recorded topics (names, types, QoS as on the robot);
- :mod:`mission.mcap.writer`: CDR encoding of any shipped type (mcap-ros2-support's encoder),
  the MCAP file (mcap) and the fan-out to several sinks;
- :mod:`mission.mcap.cdr`: fast packers for the messages written every step (byte-equal to
  mcap-ros2-support's encoding, which costs about a millisecond per scan);
- :mod:`mission.mcap.sim_record`: the simulator's state turned into those messages;
- :mod:`mission.mcap.live`: the same channels served to the Foxglove app over WebSocket.

The ``mcap`` and ``mcap-ros2-support`` packages are core dependencies (every run folder has a
``run.mcap`` unless ``--no-mcap``); ``foxglove-sdk`` is the optional ``live`` extra.
"""
