"""Synthetic egocentric kitchens: head motion, a procedural kitchen and its renderer.

The dataset is written in EPIC-Fields layout (:func:`make_synthetic`), so the one loader
(:func:`egocp.data.load_epic_fields`) serves real and synthetic data alike.
"""

from egocp._lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(
    __name__,
    {
        'make_synthetic': 'egocp.data.synthetic.generate',
        'check_existing_set': 'egocp.data.synthetic.generate',
        'remove_stale_set': 'egocp.data.synthetic.generate',
        'SyntheticFrames': 'egocp.data.synthetic.generate',
        'read_metadata': 'egocp.data.synthetic.generate',
        'registration_gaps': 'egocp.data.synthetic.generate',
        'METADATA_NAME': 'egocp.data.synthetic.generate',
        'GENERATOR_VERSION': 'egocp.data.synthetic.generate',
        'SCORE_UNIT_MM': 'egocp.data.synthetic.generate',
        'activity_labels': 'egocp.data.synthetic.generate',
        'ACTIVITIES': 'egocp.data.synthetic.motion',
        'Activity': 'egocp.data.synthetic.motion',
        'FPS': 'egocp.data.synthetic.motion',
        'HIGH_GROUP': 'egocp.data.synthetic.motion',
        'STYLES': 'egocp.data.synthetic.motion',
        'MotionStyle': 'egocp.data.synthetic.motion',
        'look_rotation': 'egocp.data.synthetic.motion',
        'simulate_video': 'egocp.data.synthetic.motion',
        'KitchenRenderer': 'egocp.data.synthetic.render',
        'RenderSettings': 'egocp.data.synthetic.render',
        'exposure_gain': 'egocp.data.synthetic.render',
        'Box': 'egocp.data.synthetic.scene',
        'Kitchen': 'egocp.data.synthetic.scene',
        'Station': 'egocp.data.synthetic.scene',
        'default_kitchen': 'egocp.data.synthetic.scene',
    },
)
