"""``python -m mission.detector_training [options]``: the same as ``cone-mission train-detector``."""
import sys

from mission.cli import main

if __name__ == "__main__":
    sys.exit(main(["train-detector", *sys.argv[1:]]))
