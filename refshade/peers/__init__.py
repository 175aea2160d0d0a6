"""Peers: established renderers that draw the same scenes, to measure refshade against.
"""
