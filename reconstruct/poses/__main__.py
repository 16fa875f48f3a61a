"""``python -m reconstruct.poses``: see :mod:`reconstruct.poses.command`."""
import sys

if __name__ == "__main__":
    from reconstruct.poses.command import main

    sys.exit(main(sys.argv[1:]))
