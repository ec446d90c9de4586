"""``python -m gljmpa``: the command line (:mod:`gljmpa.app.cli`)."""

from gljmpa.app.cli import entry

if __name__ == "__main__":  # not when a spawned worker process re-imports this module
    entry()
