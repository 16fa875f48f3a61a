"""``python -m foot.scene folder=DIR``: the check of :mod:`foot.scene.check`."""
import sys

if __name__ == "__main__":
    from foot.scene.check import main

    sys.exit(main(sys.argv[1:]))
