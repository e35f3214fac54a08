"""URDF models (robot, payloads, obstacles), installed as the package data ``testbed.urdf``."""
