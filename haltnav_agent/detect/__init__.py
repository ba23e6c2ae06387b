"""Object detectors: find named objects in a frame (``protocols.ObjectDetector``).

One file per detector, each registered in :data:`haltnav_agent.registry.OBJECT_DETECTORS`:
``sim`` (:mod:`.sim`) and ``openai`` (:mod:`.openai`).
"""
