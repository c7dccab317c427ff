"""Synthetic egocentric kitchens: head motion, a procedural kitchen and its renderer.

The dataset is written in EPIC-Fields layout (:func:`make_synthetic`), so the one loader
(:func:`egocp.data.load_epic_fields`) serves real and synthetic data alike.
"""

from .generate import (
    GENERATOR_VERSION,
    METADATA_NAME,
    SCORE_UNIT_MM,
    activity_labels,
    SyntheticFrames,
    check_existing_set,
    make_synthetic,
    read_metadata,
    registration_gaps,
    remove_stale_set,
)
from .motion import ACTIVITIES, FPS, HIGH_GROUP, STYLES, Activity, MotionStyle, look_rotation, simulate_video
from .render import KitchenRenderer, RenderSettings, exposure_gain
from .scene import Box, Kitchen, Station, default_kitchen

__all__ = [
    "make_synthetic", "check_existing_set", "remove_stale_set", "SyntheticFrames", "read_metadata", "registration_gaps", "METADATA_NAME",
    "GENERATOR_VERSION", "SCORE_UNIT_MM", "activity_labels", "ACTIVITIES", "Activity", "FPS", "HIGH_GROUP", "STYLES", "MotionStyle", "look_rotation",
    "simulate_video", "KitchenRenderer", "RenderSettings", "exposure_gain", "Box", "Kitchen",
    "Station", "default_kitchen",
]
