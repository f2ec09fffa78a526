"""``python -m kinotamp.cli``: the ``kinotamp`` command."""

from kinotamp.cli.dispatch import entry

if __name__ == "__main__":
    entry()
