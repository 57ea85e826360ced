"""Named random streams of one trial, all derived from the trial's seed.

Every part of a trial draws from its own stream, keyed by a fixed number, so adding a stream or
drawing more from one never changes the numbers of another, and one seed gives one trial
whatever process or worker runs it.
"""

import numpy as np

#: Fixed keys of the streams; never renumber, only add.
STREAM_KEYS = {
    "start": 0,
    "speed_phase": 1,
    "sensor_bias": 2,
    "odometry": 3,
    "range": 4,
    "magnetometer": 5,
    "link_loss": 6,
    "map_error": 7,
    "filter": 8,
    "range_faults": 9,
    "mag_faults": 10,
    "calibration": 11,
}


def as_seed_sequence(seed: int | np.random.SeedSequence) -> np.random.SeedSequence:
    """A trial's seed as a SeedSequence (an int seed ``s`` is ``SeedSequence(s)``)."""
    if isinstance(seed, np.random.SeedSequence):
        return seed
    return np.random.SeedSequence(int(seed))


def stream(seed: int | np.random.SeedSequence, name: str) -> np.random.Generator:
    """The generator of stream ``name`` of the trial seeded by ``seed``."""
    root = as_seed_sequence(seed)
    child = np.random.SeedSequence(root.entropy, spawn_key=(*root.spawn_key, STREAM_KEYS[name]))
    return np.random.Generator(np.random.PCG64(child))
