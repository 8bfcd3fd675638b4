"""Identification from measured runs: the friction map of thesis sec 4.1."""
