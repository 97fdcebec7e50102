"""Boom sub-commands (filled in below)."""


def register(sub):
    pass
