"""Diagram builders: each wires plant, controllers, sensors and loggers for one experiment."""
