"""Object detectors: find a named object in a frame (see :class:`~haltnav_agent.protocols.ObjectDetector`).

One file per detector, each registered in :data:`haltnav_agent.registry.OBJECT_DETECTORS`:
``sim`` (:mod:`.sim`), ``openai`` (:mod:`.openai`), ``transformers`` (:mod:`.transformers`).
"""
