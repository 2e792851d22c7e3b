"""``python -m spheropod ...``: the spheropod command line, run in this process."""

from . import main

if __name__ == "__main__":
    main()
