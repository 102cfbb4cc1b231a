"""Entry point of a spawned lane of ``nimc reproduce`` (:func:`~._lanes.lane_worker`)."""

from ._lanes import lane_worker

if __name__ == "__main__":
    lane_worker()
