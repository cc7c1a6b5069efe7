"""Runnable scenes: ``uniform_bed`` and ``bed_map`` (``grainheat scene ...``) and the
``validation`` scene (``grainheat validate``)."""
