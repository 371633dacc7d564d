"""Signal processing of a trial's force and motion: pure functions of arrays, the trial
axis first ((n, T) per tick), knowing nothing of a trace, a scenario or a loop.

- :mod:`~mhi_mujoco.signals.contact`: where the hand touches (contact, its stretches,
  episodes and breaks) and the force's magnitude and jumps;
- :mod:`~mhi_mujoco.signals.vibration`: the ripple in a frequency band, each contact
  filtered on its own;
- :mod:`~mhi_mujoco.signals.energy`: the force applied to the hand and the passivity
  observer;
- :mod:`~mhi_mujoco.signals.stability`: the contact's oscillation, its growth rate with
  its interval, and the verdict.

The metrics (:mod:`mhi_mujoco.loop.metrics`), the detectors (``perception``), the
analysis and the recording all use these, so that each law has one implementation.
"""
