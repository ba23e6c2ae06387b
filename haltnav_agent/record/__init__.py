"""Episodes for the robotics tool chain: ROS 2 MCAP recordings, bag replay and a Rerun view.

Nothing here is on the core import path: ``haltnav run --record`` / ``--view`` and
``haltnav replay`` import these modules when asked, and each module imports its optional
dependency (``mcap``, ``rosbags``, ``rerun-sdk``; extras ``record`` and ``view``) on first use,
raising :class:`~haltnav_agent.errors.DependencyMissing` with the install command otherwise.

- :mod:`~haltnav_agent.record.tap`: the observer that turns a navigator's events into a
  simulated-time timeline of frames, routes, map states and notes, for any :class:`Sink`.
- :mod:`~haltnav_agent.record.mcap_writer`: the sink that writes one ROS 2 ``.mcap`` per episode.
- :mod:`~haltnav_agent.record.rerun_view`: the sink that streams or saves a Rerun recording.
- :mod:`~haltnav_agent.record.bag_replay`: a scorer over the camera frames of a ROS 1 or ROS 2 bag.
"""
