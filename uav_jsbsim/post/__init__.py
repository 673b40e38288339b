"""After a run: replay files (Tacview ACMI, Google Earth KML) read from a run folder.

See :mod:`uav_jsbsim.post.export` (what ``uav-jsbsim export`` and
``logging.export`` call), :mod:`~uav_jsbsim.post.acmi`, :mod:`~uav_jsbsim.post.kml`
and :mod:`~uav_jsbsim.post.replay` (the tracks placed on the globe).
"""
