"""``python -m shooting``: the same program as the ``shooting`` command."""

from shooting.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
