"""Canonical optimal-control test problems: the link-velocity models of the VSA paper."""
