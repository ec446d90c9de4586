"""The application layer: the ``gljmpa`` command line, its bench, report tables and figures.

It may import every other layer; nothing imports it. With no arguments ``gljmpa`` runs the
paper's experiment and replays it in MuJoCo (``gljmpa simulate``).
"""
